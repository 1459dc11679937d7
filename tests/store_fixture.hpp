// A store file of the paper's problem with horizon Np (1523 regions for
// Np = 2, built in about 0.3 s; 20,125 for Np = 3, several seconds), built
// once per test binary: ctest runs every test case in a process of its own,
// so the file is kept in a shared temporary folder under a name that carries
// the binary's identity (path and modification time) and reused while it
// loads. A rebuilt binary builds afresh; files older than a day are removed.
#pragma once

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <functional>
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

inline std::string shared_store_path(int Np) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "flatmpc_test_stores";
  std::error_code ec;
  fs::create_directories(dir, ec);
  const auto now = fs::file_time_type::clock::now();
  for (const auto& f : fs::directory_iterator(dir, ec))
    if (now - f.last_write_time(ec) > std::chrono::hours(24)) fs::remove(f.path(), ec);
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  const auto stamp = fs::last_write_time(exe, ec).time_since_epoch().count();
  const std::size_t id = std::hash<std::string>{}(exe.string() + "@" + std::to_string(stamp));
  return (dir / ("np" + std::to_string(Np) + "_" + std::to_string(id) + ".fmpc")).string();
}

inline const std::string& store_with_horizon(int Np) {
  static std::map<int, std::string> paths;
  auto it = paths.find(Np);
  if (it != paths.end()) return it->second;
  const std::string out = shared_store_path(Np);
  if (!index::read_store(out)) {  // absent, or damaged: build (atomic write)
    index::Problem p = paper_problem();
    p.mpc.Np = Np;
    auto built = partition::build_partition(p, {});
    if (!built || !index::write_store(out, built.value().data)) ADD_FAILURE() << "store " << out;
  }
  return paths.emplace(Np, out).first->second;
}

}  // namespace flatmpc::testing
