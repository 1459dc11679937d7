#include "slice.hpp"

#include <charconv>
#include <cmath>
#include <map>
#include <vector>

namespace flatmpc::server {
namespace {

// Percent-decodes the few escapes a browser uses in these values.
std::string decode(const std::string& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (v[i] == '%' && i + 2 < v.size()) {
      int c = 0;
      if (std::from_chars(v.data() + i + 1, v.data() + i + 3, c, 16).ec == std::errc()) {
        out += static_cast<char>(c);
        i += 2;
        continue;
      }
    }
    out += v[i] == '+' ? ' ' : v[i];
  }
  return out;
}

// Comma-separated finite numbers; false on anything else.
bool numbers(const std::string& text, std::vector<double>* out) {
  out->clear();
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t end = std::min(text.find(',', at), text.size());
    const std::string item = text.substr(at, end - at);
    double v = 0;
    const auto r = std::from_chars(item.data(), item.data() + item.size(), v);
    if (item.empty() || r.ec != std::errc() || r.ptr != item.data() + item.size() ||
        !std::isfinite(v))
      return false;
    out->push_back(v);
    at = end + 1;
  }
  return true;
}

}  // namespace

index::Result<SliceQuery> parse_slice(const std::string& target, const index::ExplicitMpc& mpc) {
  auto bad = [](const std::string& m) {
    return index::make_error(index::ErrorCode::kInvalidArgument, m);
  };
  std::map<std::string, std::string> params;
  const std::size_t q = target.find('?');
  if (q != std::string::npos) {
    std::size_t at = q + 1;
    while (at <= target.size()) {
      const std::size_t end = std::min(target.find('&', at), target.size());
      const std::string pair = target.substr(at, end - at);
      const std::size_t eq = pair.find('=');
      if (!pair.empty()) {
        const std::string key = pair.substr(0, eq);
        if (key != "axes" && key != "at" && key != "lo" && key != "hi" && key != "res")
          return bad("unknown parameter '" + key.substr(0, 20) + "' (axes, at, lo, hi, res)");
        params[key] = eq == std::string::npos ? "" : decode(pair.substr(eq + 1));
      }
      at = end + 1;
    }
  }
  SliceQuery s;
  std::vector<double> v;
  if (!params.count("axes")) return bad("\"axes\" is missing: axes=I,J with state ids 0..5");
  if (!numbers(params["axes"], &v) || v.size() != 2 || v[0] != std::floor(v[0]) ||
      v[1] != std::floor(v[1]) || v[0] < 0 || v[0] > 5 || v[1] < 0 || v[1] > 5 || v[0] == v[1])
    return bad("\"axes\" must be two different state ids 0..5 (x y z vx vy vz)");
  s.axes = {static_cast<int>(v[0]), static_cast<int>(v[1])};
  if (params.count("at")) {
    if (!numbers(params["at"], &v) || v.size() != 6) return bad("\"at\" must be 6 finite numbers");
    for (int i = 0; i < 6; ++i) s.at(i) = v[i];
  }
  Eigen::VectorXd xlo, xhi;
  mpc.mpqp().domain.axis_bounds(&xlo, &xhi);
  for (int k = 0; k < 2; ++k) {
    s.lo[k] = xlo(s.axes[k]);
    s.hi[k] = xhi(s.axes[k]);
  }
  for (const char* key : {"lo", "hi"}) {
    if (!params.count(key)) continue;
    if (!numbers(params[key], &v) || v.size() != 2)
      return bad(std::string("\"") + key + "\" must be 2 finite numbers (one an axis)");
    auto& dst = key[0] == 'l' ? s.lo : s.hi;
    dst = {v[0], v[1]};
  }
  if (!(s.lo[0] < s.hi[0]) || !(s.lo[1] < s.hi[1])) return bad("\"lo\" must be below \"hi\"");
  if (params.count("res")) {
    if (!numbers(params["res"], &v) || v.size() != 1 || v[0] != std::floor(v[0]) || v[0] < 1 ||
        v[0] > kMaxSliceRes)
      return bad("\"res\" must be an integer 1.." + std::to_string(kMaxSliceRes));
    s.res = static_cast<int>(v[0]);
  }
  return s;
}

}  // namespace flatmpc::server
