// The HTTP request bodies on hostile text: POST /v1/control's query parser
// and the batch parser. An accepted query must hold finite numbers and must
// survive a round trip through its own JSON encoding unchanged.
#include <cmath>
#include <cstdlib>
#include <string>

#include "flatmpc/api/json_codec.hpp"
#include "fuzz_target.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();
}

void round_trip(const flatmpc::api::ControlQuery& q) {
  check(q.x.allFinite() && std::isfinite(q.psi));
  auto again = flatmpc::api::parse_control_query(flatmpc::api::query_to_json(q).dump());
  check(static_cast<bool>(again));
  check(again.value().x == q.x && again.value().psi == q.psi && again.value().mode == q.mode &&
        again.value().hint == q.hint);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (auto q = flatmpc::api::parse_control_query(text)) round_trip(q.value());
  if (auto batch = flatmpc::api::parse_batch_queries(text, 10000)) {
    check(batch.value().size() <= 10000);
    for (const auto& q : batch.value())
      if (q) round_trip(q.value());
  }
  return 0;
}
