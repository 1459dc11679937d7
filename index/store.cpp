#include "flatmpc/index/store.hpp"

#include "flatmpc/index/checksum_text.hpp"

#include "flatmpc/index/atomic_file.hpp"

#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace flatmpc::index {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the store codec writes host doubles; port it for big-endian hosts");

constexpr char kMagic[8] = {'F', 'M', 'P', 'C', 'S', 'T', 'O', 'R'};
constexpr std::uint32_t kEndianMarker = 0x01020304;
constexpr std::size_t kHeaderBytes = 48;
constexpr double kBoxGrid = 65535.0;

class Writer {
 public:
  void u8(std::uint8_t v) { buf_.push_back(v); }
  void u16(std::uint16_t v) { raw(&v, 2); }
  void u32(std::uint32_t v) { raw(&v, 4); }
  void u64(std::uint64_t v) { raw(&v, 8); }
  void f64(double v) { raw(&v, 8); }
  void varint(std::uint64_t v) {
    while (v >= 0x80) {
      buf_.push_back(static_cast<std::uint8_t>(v | 0x80));
      v >>= 7;
    }
    buf_.push_back(static_cast<std::uint8_t>(v));
  }
  void matrix(const Eigen::MatrixXd& m) {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c) f64(m(r, c));
  }
  void ids(const std::vector<int>& v) {  // sorted: delta coded
    varint(v.size());
    int prev = 0;
    for (int x : v) {
      varint(static_cast<std::uint64_t>(x - prev));
      prev = x;
    }
  }
  std::vector<std::uint8_t>& bytes() { return buf_; }

 private:
  void raw(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    buf_.insert(buf_.end(), b, b + n);
  }
  std::vector<std::uint8_t> buf_;
};

class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> b) : b_(b) {}
  bool ok() const { return ok_; }
  bool at_end() const { return pos_ == b_.size(); }
  void fail() { ok_ = false; }
  template <typename T>
  T fixed() {
    T v{};
    if (pos_ + sizeof(T) > b_.size()) {
      ok_ = false;
      return v;
    }
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  double f64() { return fixed<double>(); }
  std::uint64_t varint() {
    std::uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos_ >= b_.size()) break;
      const std::uint8_t byte = b_[pos_++];
      v |= static_cast<std::uint64_t>(byte & 0x7f) << shift;
      if (!(byte & 0x80)) return v;
    }
    ok_ = false;
    return 0;
  }
  // A count that must fit the remaining bytes at min_bytes each.
  std::size_t count(std::size_t min_bytes, std::size_t limit) {
    const std::uint64_t n = varint();
    if (!ok_ || n > limit || n * std::max<std::size_t>(min_bytes, 1) > b_.size() - pos_) {
      ok_ = false;
      return 0;
    }
    return static_cast<std::size_t>(n);
  }
  Eigen::MatrixXd matrix(Eigen::Index rows, Eigen::Index cols) {
    Eigen::MatrixXd m(rows, cols);
    for (Eigen::Index r = 0; r < rows; ++r)
      for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = f64();
    return m;
  }
  std::vector<int> ids(int limit) {
    const std::size_t n = count(1, static_cast<std::size_t>(limit));
    std::vector<int> v(n);
    std::uint64_t acc = 0;
    for (std::size_t i = 0; i < n && ok_; ++i) {
      const std::uint64_t d = varint();
      if (i > 0 && d == 0) ok_ = false;  // strictly increasing
      acc += d;
      if (acc >= static_cast<std::uint64_t>(limit)) ok_ = false;
      v[i] = static_cast<int>(acc);
    }
    return v;
  }
  std::string str(std::size_t limit) {
    const std::size_t n = count(1, limit);
    if (!ok_) return {};
    std::string s(reinterpret_cast<const char*>(b_.data() + pos_), n);
    pos_ += n;
    return s;
  }

 private:
  std::span<const std::uint8_t> b_;
  std::size_t pos_ = 0;
  bool ok_ = true;
};

Error corrupt(const std::string& what) {
  return make_error(ErrorCode::kCorrupt, what);
}

// The parameter box of X (the config only allows boxes).
void domain_box(const Polytope& X, StateVector* lo, StateVector* hi) {
  Eigen::VectorXd l, u;
  X.axis_bounds(&l, &u);
  *lo = l.cwiseMax(-1e300);
  *hi = u.cwiseMin(1e300);
}

double decode_grid(double lo, double span, double q) {
  return lo + q * (span / kBoxGrid);
}

void write_polytope(Writer& w, const Polytope& p) {
  w.varint(p.rows());
  for (int r = 0; r < p.rows(); ++r) {
    for (int c = 0; c < p.dim(); ++c) w.f64(p.H(r, c));
    w.f64(p.h(r));
  }
}

Polytope read_polytope(Reader& rd, int dim) {
  Polytope p;
  const std::size_t rows = rd.count(8 * (dim + 1), 100000);
  p.H.resize(static_cast<Eigen::Index>(rows), dim);
  p.h.resize(static_cast<Eigen::Index>(rows));
  for (std::size_t r = 0; r < rows && rd.ok(); ++r) {
    for (int c = 0; c < dim; ++c) p.H(r, c) = rd.f64();
    p.h(r) = rd.f64();
  }
  return p;
}

bool finite(const Eigen::MatrixXd& m) {
  return m.allFinite();
}

}  // namespace

std::uint64_t fnv1a64(std::span<const std::uint8_t> bytes) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::uint8_t b : bytes) h = (h ^ b) * 1099511628211ull;
  return h;
}

std::vector<std::uint8_t> encode_store(const StoreData& data) {
  const Problem& p = data.problem;
  Writer w;
  w.varint(p.name.size());
  for (char c : p.name) w.u8(static_cast<std::uint8_t>(c));
  w.f64(p.model.Ts);
  w.f64(p.model.g);
  w.f64(p.model.Tmax);
  w.f64(p.model.eps_max);
  w.varint(p.sv.s1);
  w.varint(p.sv.s2);
  w.varint(p.sv.vertices.rows());
  w.matrix(p.sv.vertices);
  write_polytope(w, p.sv.facets);
  w.varint(p.mpc.Np);
  w.matrix(p.mpc.Q);
  w.matrix(p.mpc.R);
  write_polytope(w, p.mpc.X);
  w.u8(p.mpc.terminal_cost == TerminalCost::kRiccati ? 1 : 0);
  w.matrix(p.mpc.P);
  write_polytope(w, p.mpc.terminal_set);

  StateVector dlo, dhi;
  domain_box(p.mpc.X, &dlo, &dhi);
  w.varint(data.regions.size());
  for (const StoredRegion& r : data.regions) {
    w.ids(r.active);
    w.ids(r.facets);
    for (int d = 0; d < kStateDim; ++d) {
      // The nearest grid point, moved one step outward when decoding it would
      // not contain the bound; a bound read from a store re-encodes as is.
      const double span = dhi(d) - dlo(d);
      double ql = std::clamp(std::round((r.lower(d) - dlo(d)) / span * kBoxGrid), 0.0, kBoxGrid);
      if (ql > 0 && decode_grid(dlo(d), span, ql) > r.lower(d)) ql -= 1;
      double qh = std::clamp(std::round((r.upper(d) - dlo(d)) / span * kBoxGrid), 0.0, kBoxGrid);
      if (qh < kBoxGrid && decode_grid(dlo(d), span, qh) < r.upper(d)) qh += 1;
      w.u16(static_cast<std::uint16_t>(ql));
      w.u16(static_cast<std::uint16_t>(qh));
    }
  }
  std::vector<std::uint8_t> payload = std::move(w.bytes());

  Writer h;
  for (char c : kMagic) h.u8(static_cast<std::uint8_t>(c));
  h.u32(kStoreFormatVersion);
  h.u32(kEndianMarker);
  h.u64(payload.size());
  h.u64(fnv1a64(payload));
  h.u64(data.regions.size());
  h.u64(0);
  std::vector<std::uint8_t> out = std::move(h.bytes());
  out.insert(out.end(), payload.begin(), payload.end());
  return out;
}

Result<StoreData> decode_store(std::span<const std::uint8_t> bytes, StoreFileInfo* info) {
  if (bytes.size() < kHeaderBytes || std::memcmp(bytes.data(), kMagic, 8) != 0) {
    return corrupt("not a flatmpc store (bad magic)");
  }
  Reader hd(bytes.subspan(8, kHeaderBytes - 8));
  const auto version = hd.fixed<std::uint32_t>();
  const auto endian = hd.fixed<std::uint32_t>();
  const auto payload_bytes = hd.fixed<std::uint64_t>();
  const auto checksum = hd.fixed<std::uint64_t>();
  const auto region_count = hd.fixed<std::uint64_t>();
  if (endian != kEndianMarker) return corrupt("store written with another byte order");
  if (region_count == 0) return corrupt("the store has no regions");
  if (version != kStoreFormatVersion) {
    return corrupt("store format version " + std::to_string(version) + ", this flatmpc reads " +
                   std::to_string(kStoreFormatVersion) + " (rebuild it with flatmpc build)");
  }
  if (payload_bytes != bytes.size() - kHeaderBytes) {
    return corrupt("store truncated or padded: header says " + std::to_string(payload_bytes) +
                   " payload bytes, file has " + std::to_string(bytes.size() - kHeaderBytes));
  }
  const auto payload = bytes.subspan(kHeaderBytes);
  if (fnv1a64(payload) != checksum) return corrupt("store checksum mismatch (corrupted file)");

  Reader rd(payload);
  StoreData data;
  Problem& p = data.problem;
  p.name = rd.str(4096);
  p.model.Ts = rd.f64();
  p.model.g = rd.f64();
  p.model.Tmax = rd.f64();
  p.model.eps_max = rd.f64();
  p.sv.s1 = static_cast<int>(rd.varint());
  p.sv.s2 = static_cast<int>(rd.varint());
  const std::size_t nv = rd.count(24, 1000000);
  p.sv.vertices = rd.matrix(static_cast<Eigen::Index>(nv), kInputDim);
  p.sv.facets = read_polytope(rd, kInputDim);
  p.mpc.Np = static_cast<int>(rd.varint());
  p.mpc.Q = rd.matrix(kStateDim, kStateDim);
  p.mpc.R = rd.matrix(kInputDim, kInputDim);
  p.mpc.X = read_polytope(rd, kStateDim);
  const std::uint8_t tc = rd.fixed<std::uint8_t>();
  p.mpc.terminal_cost = tc == 1 ? TerminalCost::kRiccati : TerminalCost::kNone;
  p.mpc.P = rd.matrix(kStateDim, kStateDim);
  p.mpc.terminal_set = read_polytope(rd, kStateDim);
  if (!rd.ok()) return corrupt("store problem section is malformed");
  if (tc > 1 || p.mpc.Np < 1 || p.mpc.Np > 20 || !(p.model.Ts > 0) || !(p.model.g > 0) ||
      !(p.model.Tmax > p.model.g) || !(p.model.eps_max > 0 && p.model.eps_max < 1.6) ||
      !finite(p.mpc.Q) || !finite(p.mpc.R) || !finite(p.mpc.P) || !finite(p.mpc.X.H) ||
      !finite(p.mpc.X.h) || !finite(p.sv.facets.H) || !finite(p.sv.facets.h) ||
      !finite(p.sv.vertices) || p.sv.facets.rows() == 0 || p.mpc.X.rows() == 0) {
    return corrupt("store problem section holds invalid values");
  }
  const int m = p.mpc.Np * (p.sv.facets.rows() + p.mpc.X.rows()) + p.mpc.terminal_set.rows();
  const int candidate_rows = m + p.mpc.X.rows();
  StateVector dlo, dhi;
  domain_box(p.mpc.X, &dlo, &dhi);

  const std::size_t n = rd.count(26, 100'000'000);
  if (n != region_count) return corrupt("store region count disagrees with its header");
  data.regions.resize(n);
  for (std::size_t i = 0; i < n && rd.ok(); ++i) {
    StoredRegion& r = data.regions[i];
    r.active = rd.ids(m);
    r.facets = rd.ids(candidate_rows);
    if (static_cast<int>(r.active.size()) > kInputDim * p.mpc.Np) rd.fail();
    for (int d = 0; d < kStateDim; ++d) {
      const double span = dhi(d) - dlo(d);
      r.lower(d) = decode_grid(dlo(d), span, rd.fixed<std::uint16_t>());
      r.upper(d) = decode_grid(dlo(d), span, rd.fixed<std::uint16_t>());
    }
  }
  if (!rd.ok() || !rd.at_end()) return corrupt("store region section is malformed");
  if (info) {
    info->bytes = bytes.size();
    info->checksum = checksum;
    info->version = version;
  }
  return data;
}

Result<StoreFileInfo> write_store(const std::string& path, const StoreData& data) {
  const std::vector<std::uint8_t> bytes = encode_store(data);
  const Status written = write_file_atomically(
      path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
  if (!written) return written.error();
  StoreFileInfo info;
  info.bytes = bytes.size();
  info.checksum = fnv1a64(std::span(bytes).subspan(kHeaderBytes));
  info.version = kStoreFormatVersion;
  return info;
}

Result<StoreData> read_store(const std::string& path, StoreFileInfo* info) {
  // Only a regular file of bounded size: a directory made the stream throw,
  // a FIFO blocked and /dev/zero read for ever.
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st))
    return make_error(ErrorCode::kIo, path + ": cannot open (no such file)");
  if (!std::filesystem::is_regular_file(st))
    return make_error(ErrorCode::kIo, path + ": not a regular file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) return make_error(ErrorCode::kIo, path + ": cannot read its size");
  if (size > kMaxStoreBytes)
    return make_error(ErrorCode::kCorrupt, path + ": " + std::to_string(size) +
                                               " bytes, more than a store may have (" +
                                               std::to_string(kMaxStoreBytes) + ")");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) return make_error(ErrorCode::kIo, path + ": cannot open");
    const std::size_t got = bytes.empty() ? 0 : std::fread(bytes.data(), 1, bytes.size(), f);
    const bool failed = std::ferror(f) != 0;
    std::fclose(f);
    if (failed || got != bytes.size()) return make_error(ErrorCode::kIo, path + ": read failed");
  }
  auto r = decode_store(bytes, info);
  if (!r) return make_error(r.error().code, path + ": " + r.error().message);
  return r;
}

std::string checksum_text(std::uint64_t checksum) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(checksum));
  return text;
}

}  // namespace flatmpc::index
