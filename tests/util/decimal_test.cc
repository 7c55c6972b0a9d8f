#include "util/decimal.h"

#include <cmath>
#include <cstdlib>
#include <limits>

#include "gtest/gtest.h"

namespace trajpred {
namespace {

TEST(ExactDecimalTest, IsPercentGWhereThatIsExact) {
  EXPECT_EQ(ExactDecimal(0.001), "0.001");
  EXPECT_EQ(ExactDecimal(0.3), "0.3");
  EXPECT_EQ(ExactDecimal(0.2), "0.2");
  EXPECT_EQ(ExactDecimal(0.01), "0.01");
  EXPECT_EQ(ExactDecimal(1), "1");
  EXPECT_EQ(ExactDecimal(0), "0");
  EXPECT_EQ(ExactDecimal(1e-4), "0.0001");
  EXPECT_EQ(ExactDecimal(-12.5), "-12.5");
}

TEST(ExactDecimalTest, ReadsBackAsTheSameDouble) {
  // %g would give 0.00123457 and 0.333333: other values.
  EXPECT_EQ(ExactDecimal(0.0012345678), "0.0012345678");
  EXPECT_EQ(ExactDecimal(1.0 / 3), "0.3333333333333333");
  for (double v : {0.0012345678, 1.0 / 3, 0.1 + 0.2, 3.2000000000000002, 1e-300, 1e300,
                   std::numeric_limits<double>::denorm_min(), std::numeric_limits<double>::max(),
                   std::nextafter(0.001, 1.0)}) {
    EXPECT_EQ(std::strtod(ExactDecimal(v).c_str(), nullptr), v) << ExactDecimal(v);
  }
}

}  // namespace
}  // namespace trajpred
