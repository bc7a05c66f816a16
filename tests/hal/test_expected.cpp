#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "facet/hal/error.h"

namespace facet {
namespace {

Result<int> parse_positive(int v) {
  if (v <= 0) return fail(ERANGE, "value " + std::to_string(v) + " is not positive");
  return v;
}

TEST(Expected, HoldsValueOrError) {
  auto ok = parse_positive(3);
  ASSERT_TRUE(ok);
  EXPECT_EQ(*ok, 3);
  auto bad = parse_positive(-1);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ERANGE);
  EXPECT_EQ(bad.error().to_string(), "ERANGE: value -1 is not positive");
  EXPECT_EQ(bad.value_or(7), 7);
}

TEST(Expected, MoveOnlyValues) {
  Result<std::unique_ptr<int>> r = std::make_unique<int>(5);
  ASSERT_TRUE(r);
  std::unique_ptr<int> p = std::move(*r);
  EXPECT_EQ(*p, 5);
}

TEST(Expected, VoidSpecialisation) {
  Result<void> ok;
  EXPECT_TRUE(ok);
  Result<void> bad = fail(ENODEV, "camera gone");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ENODEV);
}

TEST(ExpectedDeath, WrongAlternativeAborts) {
  auto bad = parse_positive(0);
  EXPECT_DEATH((void)bad.value(), "value\\(\\) called on an error");
}

TEST(ErrnoName, KnownAndUnknown) {
  EXPECT_EQ(errno_name(ENOENT), "ENOENT");
  EXPECT_EQ(errno_name(9999), "E9999");
}

}  // namespace
}  // namespace facet
