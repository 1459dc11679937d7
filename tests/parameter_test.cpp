// rounded_to_float (index/parameter.hpp): the state a float controller sees,
// entry by entry. Eigen 3.4.0's x.cast<float>().cast<double>() on a fixed
// 6-vector at -O2, and a plain loop of casts at GCC 12's -O3, left the last
// two entries unrounded, so the embedded workload's library answers and the
// float export's stored centres were taken at states the float code never
// sees.
#include "flatmpc/index/parameter.hpp"

#include <gtest/gtest.h>

#include "flatmpc/index/problem.hpp"

namespace flatmpc::index {
namespace {

TEST(RoundedToFloat, RoundsEveryEntryOfAState) {
  // Through a volatile, so that the compiler cannot fold the rounding away
  // at compile time: the defect was in the code it generates for x unknown.
  volatile double offset = 1e-9;
  StateVector x;
  for (int i = 0; i < kStateDim; ++i) x(i) = 0.1 * (i + 1) + offset;
  const StateVector y = rounded_to_float(x);
  for (int i = 0; i < kStateDim; ++i) {
    EXPECT_EQ(y(i), static_cast<double>(static_cast<float>(x(i)))) << "entry " << i;
    EXPECT_NE(y(i), x(i)) << "entry " << i;  // none of them is a float
  }
  ParamVector p(3);
  p << 1.0 + 1e-12, -3.3, 7e-40;
  const ParamVector q = rounded_to_float(p);
  ASSERT_EQ(q.size(), 3);
  EXPECT_EQ(q(0), 1.0);
  EXPECT_EQ(q(1), static_cast<double>(-3.3f));
  EXPECT_EQ(q(2), static_cast<double>(7e-40f));  // a subnormal float
}

}  // namespace
}  // namespace flatmpc::index
