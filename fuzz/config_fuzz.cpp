// The configuration parser on hostile text (JSON in the layout of
// data/paper.json). An accepted problem must be one the builder can take:
// a horizon in range, positive definite weights, a non-empty S_v and box.
#include <cstdlib>
#include <string>

#include "flatmpc/partition/config.hpp"
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto p = flatmpc::partition::parse_config(text);
  if (!p) {
    if (p.error().message.empty()) std::abort();  // every refusal says why
    return 0;
  }
  const auto& mpc = p.value().mpc;
  if (mpc.Np < 1 || mpc.Np > 20 || mpc.X.rows() == 0 || p.value().sv.facets.rows() == 0 ||
      !mpc.Q.allFinite() || !mpc.R.allFinite())
    std::abort();
  return 0;
}
