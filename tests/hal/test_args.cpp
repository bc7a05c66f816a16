// The command-line reader of the tools and facetd: values, flags, and the errors that name a bad option.
#include <gtest/gtest.h>

#include <vector>

#include "facet/hal/args.h"

using facet::hal::Args;

namespace {

Args parse(std::vector<const char*> argv, const std::vector<std::string>& flags,
           const std::vector<std::string>& options = {}) {
  argv.insert(argv.begin(), "tool");
  return Args(int(argv.size()), const_cast<char**>(argv.data()), flags, options);
}

std::string error_of(std::vector<const char*> argv, const std::vector<std::string>& flags,
                     const std::vector<std::string>& options = {}) {
  try {
    parse(std::move(argv), flags, options);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Args, ReadsValuesFlagsAndPositionals) {
  const Args a = parse({"sub", "--rate", "0.7", "--fast", "--rate", "0.5"}, {"fast"}, {"rate"});
  EXPECT_EQ(a.positional, std::vector<std::string>{"sub"});
  EXPECT_TRUE(a.has("fast"));
  EXPECT_DOUBLE_EQ(a.number("rate", 1), 0.5);  // the last one given wins
  EXPECT_DOUBLE_EQ(a.number("absent", 3), 3);
}

TEST(Args, RefusesAnUnknownOptionByNameWhenTheToolListsItsOptions) {
  EXPECT_EQ(error_of({"--learning-rat", "0.5"}, {"fast"}, {"learning-rate"}), "unknown option --learning-rat (see --help)");
  EXPECT_EQ(error_of({"--fasst"}, {"fast"}, {"learning-rate"}), "unknown option --fasst (see --help)");
  EXPECT_EQ(error_of({"--learning-rate", "0.5", "--fast"}, {"fast"}, {"learning-rate"}), "");
  // An empty list takes no option with a value at all.
  EXPECT_EQ(error_of({"--anything", "1"}, {"fast"}), "unknown option --anything (see --help)");
}

TEST(Args, NamesAMissingValueAndANonNumber) {
  EXPECT_EQ(error_of({"--rate", "--fast"}, {"fast"}, {"rate"}),
            "--rate needs a value (or is not an option of this tool; see --help)");
  const Args a = parse({"--rate", "fast"}, {}, {"rate"});
  EXPECT_THROW(a.number("rate", 1), std::runtime_error);
}

TEST(Args, NumbersAreCheckedWholeAndInRange) {
  const Args a = parse({"--n", "12", "--x", "0.25", "--bad", "12abc", "--big", "99999999999999999999", "--neg", "-5"}, {},
                       {"n", "x", "bad", "big", "neg"});
  EXPECT_EQ(a.integer("n", 0, 1, 64), 12);
  EXPECT_DOUBLE_EQ(a.number("x", 0, 0, 1), 0.25);
  auto message = [](auto f) {
    try {
      f();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(message([&] { a.integer("bad", 0); }), "--bad: not a whole number: 12abc");
  EXPECT_EQ(message([&] { a.integer("x", 0); }), "--x: not a whole number: 0.25");
  EXPECT_EQ(message([&] { a.integer("big", 0); }), "--big: not a whole number: 99999999999999999999");
  EXPECT_EQ(message([&] { a.integer("neg", 0, 0, 10); }), "--neg: -5 is outside [0, 10]");
  EXPECT_EQ(message([&] { a.number("n", 0, 0, 1); }), "--n: 12 is outside [0, 1]");
  EXPECT_EQ(message([&] { a.integer("n", 0, 1, 64); }), "");
}
