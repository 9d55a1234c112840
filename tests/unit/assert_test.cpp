// GS_ASSERT and GS_VALIDATE (base/assert.h). This file turns GS_ASSERT on whatever the build, so
// that the failure path is tested in release too; GS_VALIDATE follows the build (on in asan).
#ifndef GS_ENABLE_ASSERTS
#define GS_ENABLE_ASSERTS
#endif
#include "base/assert.h"

#include <gtest/gtest.h>

namespace {

int Twice(int x) {
  GS_ASSERT(x >= 0, "Twice takes a count");
  return 2 * x;
}

TEST(AssertDeathTest, AFailedAssertionNamesItsConditionAndReasonAndAborts) {
  EXPECT_EQ(Twice(3), 6);
  EXPECT_DEATH(Twice(-1),
               "assert_test.cpp:[0-9]+: assertion failed: x >= 0 \\(Twice takes a count\\)");
}

TEST(AssertTest, AValidationIsEvaluatedOnlyWhereTheBuildAsksForIt) {
  int evaluated = 0;
  GS_VALIDATE(++evaluated > 0, "counts its evaluations");
#if defined(GS_ENABLE_VALIDATE)
  EXPECT_EQ(evaluated, 1);
#else
  EXPECT_EQ(evaluated, 0);
#endif
}

}  // namespace
