#include "fit/fit.h"

#include <gtest/gtest.h>

TEST(Fit, Placeholder) {
  SUCCEED();
}
