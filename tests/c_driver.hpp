// The C exports' host harness (c_export_test, c_solve_export_test): an
// exported controller in dir compiled with a test driver as C99 under
// -pedantic -Wall -Wextra -Werror, run on dir/queries.txt.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

namespace flatmpc::testing {

// The lines of dir/answers.txt, as the driver (source text) wrote them;
// opt is the optimisation flag. Compile or run failures are test failures.
inline std::vector<std::string> run_c_driver(const std::string& dir, const char* driver,
                                             const char* opt) {
  std::ofstream(dir + "/driver.c") << driver;
  const std::string cc =
      std::string(FLATMPC_C_COMPILER) + " -std=c99 -pedantic -Wall -Wextra -Werror " + opt + " -I" +
      dir + " " + dir + "/driver.c " + dir + "/flatmpc_controller.c -lm -o " + dir + "/driver";
  EXPECT_EQ(std::system(cc.c_str()), 0) << cc;
  const std::string runit = dir + "/driver " + dir + "/queries.txt " + dir + "/answers.txt";
  EXPECT_EQ(std::system(runit.c_str()), 0) << runit;
  std::vector<std::string> lines;
  std::ifstream a(dir + "/answers.txt");
  for (std::string line; std::getline(a, line);) lines.push_back(line);
  return lines;
}

}  // namespace flatmpc::testing
