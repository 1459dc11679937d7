// The client's decoder of a server's control answer (HTTP body) on hostile
// text: a lying or broken server must give an error, never a crash or an
// exception, and an accepted answer holds finite numbers and survives a
// round trip through its own JSON encoding.
#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "flatmpc/api/json_codec.hpp"
#include "fuzz_target.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return 0;
  auto c = flatmpc::api::control_from_json(j);
  if (!c) return 0;
  const flatmpc::index::Control& a = c.value();
  check(a.v.allFinite() && std::isfinite(a.u.thrust) && std::isfinite(a.cost));
  auto again = flatmpc::api::control_from_json(
      nlohmann::json::parse(flatmpc::api::control_to_json(a).dump()));
  check(static_cast<bool>(again));
  check(again.value().region == a.region && again.value().v == a.v &&
        again.value().fallback == a.fallback && again.value().cost == a.cost);
  return 0;
}
