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

// Writes a mono .y4m of `frames` flat grey w×h frames at 25 fps; `cut` > 0 appends one more
// frame cut after `cut` bytes of its plane (a damaged file). Returns `path`.
std::string write_mono_y4m(const std::string& path, int w, int h, int frames, size_t cut = 0);

}  // namespace facet::test

// Skips the current test with a message when the shared data (or `rel` inside it) is absent.
#define FACET_REQUIRE_DATA(rel)                                                       \
  do {                                                                                \
    if (::facet::test::data_dir().empty()) GTEST_SKIP() << "no data folder: set FACET_DATA or place ../shared/data"; \
    if (!std::string(rel).empty() && !std::filesystem::exists(::facet::test::data_dir() + "/" + (rel))) \
      GTEST_SKIP() << "data file absent: " << (rel);                                   \
  } while (0)
