#include <cstdio>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/codegen/c_export.hpp"
#include "flatmpc/index/explicit_mpc.hpp"

namespace flatmpc::app {

int run_export(const ExportArgs& a) {
  auto mpc = index::ExplicitMpc::load(a.store);
  if (!mpc) return fail("export", mpc.error().message);
  const codegen::Precision precision =
      a.precision == "double" ? codegen::Precision::kDouble : codegen::Precision::kFloat;
  auto code = codegen::export_c(mpc.value(), precision, a.store);
  if (!code) return fail("export", code.error().message);
  if (auto s = codegen::write_c_export(code.value(), a.out); !s)
    return fail("export", s.error().message);
  std::printf(
      "wrote %s/flatmpc_controller.h and %s/flatmpc_controller.c (%s, %zu regions, %zu + %zu bytes "
      "of C)\n",
      a.out.c_str(), a.out.c_str(), a.precision.c_str(), mpc.value().regions().size(),
      code.value().header.size(), code.value().source.size());
  return kExitOk;
}

}  // namespace flatmpc::app
