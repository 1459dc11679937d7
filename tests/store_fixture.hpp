// A store file of the paper's problem with horizon Np (1523 regions for
// Np = 2, built in about 0.3 s), written once per test process to a
// process-unique temporary path.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <map>
#include <string>

#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/builder.hpp"
#include "test_support.hpp"

namespace flatmpc::testing {

inline std::string temp_path(const std::string& stem) {
  return (std::filesystem::temp_directory_path() /
          ("flatmpc_" + stem + "_" + std::to_string(getpid())))
      .string();
}

inline const std::string& store_with_horizon(int Np) {
  static std::map<int, std::string> paths;
  auto it = paths.find(Np);
  if (it != paths.end()) return it->second;
  index::Problem p = paper_problem();
  p.mpc.Np = Np;
  auto built = partition::build_partition(p, {});
  const std::string out = temp_path("np" + std::to_string(Np)) + ".fmpc";
  if (!built || !index::write_store(out, built.value().data)) ADD_FAILURE() << "store " << out;
  return paths.emplace(Np, out).first->second;
}

}  // namespace flatmpc::testing
