// The tools' command-line reader: values, flags, and the errors that name a bad option.
#include <gtest/gtest.h>

#include <vector>

#include "tools/cli.h"

using facet::tracker::tools::Args;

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
  // Without a list every option with a value is taken (the tools that do not list theirs).
  EXPECT_EQ(error_of({"--anything", "1"}, {"fast"}), "");
}

TEST(Args, NamesAMissingValueAndANonNumber) {
  EXPECT_EQ(error_of({"--rate", "--fast"}, {"fast"}, {"rate"}),
            "--rate needs a value (or is not an option of this tool; see --help)");
  const Args a = parse({"--rate", "fast"}, {}, {"rate"});
  EXPECT_THROW(a.number("rate", 1), std::runtime_error);
}
