// Config files from a careless user or a hostile host: NUL bytes, deep nesting, huge files and
// floods of unknown keys are refused with a bounded report (never a crash or a gigabyte), an
// unknown camera scheme is caught before run time, and a failed save leaves no temporary file.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "facet/firmware/config.h"
#include "facet/firmware/config_store.h"
#include "sink_validator_fixture.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

bool has_issue(const Issues& issues, const std::string& path, const std::string& text) {
  for (const auto& i : issues) {
    if (i.path == path && i.message.find(text) != std::string::npos) return true;
  }
  return false;
}

std::string dump(const Issues& issues) {
  std::string s;
  for (size_t i = 0; i < issues.size() && i < 5; ++i) s += issues[i].to_string() + "\n";
  return s;
}

TEST(ConfigRobustness, NulByteIsRefusedNotTheEndOfTheFile) {
  const std::string text = std::string(R"({"schema_version": 1})") + '\0' + "garbage";
  Issues issues;
  EXPECT_FALSE(config_from_text(text, issues, test::fake_sink_validator()));
  EXPECT_TRUE(has_issue(issues, "", "NUL byte at offset 21")) << dump(issues);
}

TEST(ConfigRobustness, DeepNestingIsRefusedWithoutRecursingIntoIt) {
  const int depth = 200000;  // far beyond what a recursive copy survives on an 8 MB stack
  std::string text = R"({"schema_version": 1, "sinks": {"file": {"path": )" + std::string(depth, '[') +
                     std::string(depth, ']') + "}}}";
  Issues issues;
  EXPECT_FALSE(config_from_text(text, issues, test::fake_sink_validator()));
  EXPECT_TRUE(has_issue(issues, "", "nested deeper than 32")) << dump(issues);
  // An ordinary file still passes.
  std::string ok = R"({"schema_version": 1, "sinks": {"file": {"path": "x"}}, "controls": {"gain": {}}})";
  Issues none;
  EXPECT_TRUE(config_from_text(ok, none, test::fake_sink_validator())) << dump(none);
}

TEST(ConfigRobustness, AFloodOfUnknownKeysGivesABoundedReport) {
  std::string text = R"({"schema_version": 1)";
  for (int i = 0; i < 60000; ++i) text += ",\"k" + std::to_string(i) + "\":0";
  text += "}";
  ASSERT_LT(text.size(), size_t(1) << 20);
  Issues issues;
  EXPECT_FALSE(config_from_text(text, issues, test::fake_sink_validator()));
  EXPECT_LE(issues.size(), 101u);
  EXPECT_TRUE(has_issue(issues, "k0", "unknown field"));
  EXPECT_TRUE(has_issue(issues, "", "further issues not listed"));
}

TEST(ConfigRobustness, FilesBeyondOneMebibyteAreNotRead) {
  auto dir = test::scratch_dir("cfg_big");
  std::string path = dir + "/big.json";
  std::ofstream(path) << R"({"schema_version": 1)" << std::string(2 << 20, ' ') << "}";
  auto r = load_config(path, test::fake_sink_validator());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("larger than 1048576 bytes"), std::string::npos) << r.error().message;
  // A device that never ends is bounded the same way.
  auto z = read_config_file("/dev/zero");
  ASSERT_FALSE(z);
  EXPECT_EQ(z.error().code, EFBIG);
}

TEST(ConfigRobustness, UnknownCameraSchemeIsCaughtByTheChecker) {
  Issues issues;
  EXPECT_FALSE(config_from_text(R"({"schema_version": 1, "camera": {"uri": "webcam:/dev/video0"}})", issues,
                                test::fake_sink_validator()));
  EXPECT_TRUE(has_issue(issues, "camera.uri", "unknown scheme 'webcam'")) << dump(issues);
  Issues ok;
  EXPECT_TRUE(config_from_text(R"({"schema_version": 1, "camera": {"uri": "v4l2:/dev/video3"}})", ok,
                               test::fake_sink_validator()));
}

TEST(ConfigRobustness, MaxBadFramesIsReadAndRangeChecked) {
  Issues issues;
  auto c = config_from_text(R"({"schema_version": 1, "camera": {"max_bad_frames": 7}})", issues,
                            test::fake_sink_validator());
  ASSERT_TRUE(c) << dump(issues);
  EXPECT_EQ(c->camera.max_bad_frames, 7);
  EXPECT_FALSE(config_from_text(R"({"schema_version": 1, "camera": {"max_bad_frames": 0}})", issues,
                                test::fake_sink_validator()));
  EXPECT_TRUE(has_issue(issues, "camera.max_bad_frames", "out of range")) << dump(issues);
}

TEST(ConfigRobustness, AFailedSaveLeavesNoTemporaryFile) {
  auto dir = test::scratch_dir("cfg_tmp");
  const std::string path = dir + "/config.json";
  std::filesystem::create_directories(path);  // the destination is a folder: the rename fails
  nlohmann::json doc = {{"schema_version", 1}};
  auto r = save_config(path, doc, test::fake_sink_validator());
  ASSERT_FALSE(r);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
}

}  // namespace
}  // namespace facet::firmware
