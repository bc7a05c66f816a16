#pragma once
// Test helpers: the shared data folder (skip when absent) and scratch folders.

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace facet::test {

// $FACET_DATA or ../shared/data; empty when absent.
std::string data_dir();

// A fresh empty folder under the system temp dir, removed at process exit.
std::string scratch_dir(const std::string& tag);

// Runs `command` through the shell with stderr joined to stdout; the exit status (−1 if it did not
// exit normally) and everything it printed.
struct CommandResult {
  int status = -1;
  std::string out;
};
CommandResult run_command(const std::string& command);

}  // namespace facet::test

// Skips the current test with a message when the shared data (or `rel` inside it) is absent.
#define FACET_REQUIRE_DATA(rel)                                                       \
  do {                                                                                \
    if (::facet::test::data_dir().empty()) GTEST_SKIP() << "no data folder: set FACET_DATA or place ../shared/data"; \
    if (!std::string(rel).empty() && !std::filesystem::exists(::facet::test::data_dir() + "/" + (rel))) \
      GTEST_SKIP() << "data file absent: " << (rel);                                   \
  } while (0)
