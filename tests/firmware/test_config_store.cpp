// Atomic config save: a simulated crash before each step leaves a loadable good file (the old or the
// new one), never a bad one; an invalid document never replaces a good file; the backup holds the last
// good content; schema versions survive an update and a rollback.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "facet/firmware/config_store.h"
#include "sink_validator_fixture.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The field that tells the saved versions apart.
json doc_with_flag(bool flag) {
  return {{"schema_version", 1}, {"tracker", {{"fixed_point", flag}}}};
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

bool loaded_flag(const std::string& path) {
  auto l = load_config(path, test::fake_sink_validator());
  EXPECT_TRUE(l) << (l ? "" : l.error().message);
  return l && l->config.tracker.fixed_point;
}

TEST(ConfigStore, SaveThenLoadRoundTrips) {
  std::string dir = test::scratch_dir("cfgstore");
  std::string path = dir + "/config.json";
  ASSERT_TRUE(save_config(path, doc_with_flag(true), test::fake_sink_validator()));
  EXPECT_TRUE(loaded_flag(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_FALSE(fs::exists(path + ".bak"));  // nothing was there before
  ASSERT_TRUE(save_config(path, doc_with_flag(false), test::fake_sink_validator()));
  EXPECT_FALSE(loaded_flag(path));
  // The backup is the previous good file.
  auto bak = load_config(path + ".bak", test::fake_sink_validator());
  ASSERT_TRUE(bak);
  EXPECT_TRUE(bak->config.tracker.fixed_point);
}

TEST(ConfigStore, InvalidDocumentNeverReplacesAGoodFile) {
  std::string path = test::scratch_dir("cfgstore") + "/config.json";
  ASSERT_TRUE(save_config(path, doc_with_flag(true), test::fake_sink_validator()));
  json bad = {{"schema_version", 1}, {"tracker", {{"fixed_point", "yes"}}}, {"camera", {{"timeout_ms", 1}}}};
  auto r = save_config(path, bad, test::fake_sink_validator());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EINVAL);
  EXPECT_NE(r.error().message.find("tracker.fixed_point"), std::string::npos);
  EXPECT_NE(r.error().message.find("camera.timeout_ms"), std::string::npos);
  EXPECT_TRUE(loaded_flag(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

class CrashDuringSave : public ::testing::TestWithParam<SaveFaults::Step> {};

TEST_P(CrashDuringSave, LeavesTheOldOrTheNewGoodFile) {
  const SaveFaults::Step step = GetParam();
  std::string path = test::scratch_dir("cfgcrash") + "/config.json";
  ASSERT_TRUE(save_config(path, doc_with_flag(false), test::fake_sink_validator()));
  ASSERT_TRUE(save_config(path, doc_with_flag(false), test::fake_sink_validator()));  // now a .bak exists too

  SaveFaults faults;
  faults.crash_before = [&](SaveFaults::Step s) { return s == step; };
  auto r = save_config(path, doc_with_flag(true), test::fake_sink_validator(), &faults);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EINTR);

  // After the "reboot": the file loads, from FILE itself (never needing the backup), and holds the
  // old content if the crash came before the rename, the new one after it.
  auto l = load_config(path, test::fake_sink_validator());
  ASSERT_TRUE(l) << l.error().message;
  EXPECT_EQ(l->path, path);
  bool renamed = step == SaveFaults::Step::kSyncDir;
  EXPECT_EQ(l->config.tracker.fixed_point, renamed) << "crash before " << to_string(step);
  // The backup is always a good file.
  auto bak = load_config(path + ".bak", test::fake_sink_validator());
  ASSERT_TRUE(bak) << bak.error().message;
  EXPECT_FALSE(bak->config.tracker.fixed_point);

  // And the next save after the reboot succeeds over any leftover temp file.
  ASSERT_TRUE(save_config(path, doc_with_flag(true), test::fake_sink_validator()));
  EXPECT_TRUE(loaded_flag(path));
  EXPECT_FALSE(fs::exists(path + ".tmp"));
}

INSTANTIATE_TEST_SUITE_P(EachStep, CrashDuringSave,
                         ::testing::Values(SaveFaults::Step::kWriteTemp, SaveFaults::Step::kSyncTemp,
                                           SaveFaults::Step::kBackup, SaveFaults::Step::kRename,
                                           SaveFaults::Step::kSyncDir),
                         [](const auto& info) {
                           std::string n(to_string(info.param));
                           for (auto& c : n) c = c == '-' ? '_' : c;
                           return n;
                         });

TEST(ConfigStore, CorruptFileFallsBackToTheBackup) {
  std::string path = test::scratch_dir("cfgstore") + "/config.json";
  ASSERT_TRUE(save_config(path, doc_with_flag(true), test::fake_sink_validator()));
  ASSERT_TRUE(save_config(path, doc_with_flag(false), test::fake_sink_validator()));
  write_text(path, "{\"schema_version\": 1, \"tracker\": {\"fixed_po");  // torn by something outside facetd
  auto l = load_config(path, test::fake_sink_validator());
  ASSERT_TRUE(l) << l.error().message;
  EXPECT_EQ(l->path, path + ".bak");
  EXPECT_TRUE(l->config.tracker.fixed_point);
  ASSERT_FALSE(l->skipped.empty());
  EXPECT_NE(l->skipped[0].message.find("not valid JSON"), std::string::npos);
  // Saving again must not copy the corrupt file over the good backup.
  ASSERT_TRUE(save_config(path, doc_with_flag(false), test::fake_sink_validator()));
  auto bak = load_config(path + ".bak", test::fake_sink_validator());
  ASSERT_TRUE(bak);
  EXPECT_TRUE(bak->config.tracker.fixed_point);
}

TEST(ConfigStore, NoUsableFileReportsEveryCandidate) {
  std::string path = test::scratch_dir("cfgstore") + "/config.json";
  auto none = load_config(path, test::fake_sink_validator());
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ENOENT);
  write_text(path, R"({"schema_version": 1, "log_level": 3})");
  auto bad = load_config(path, test::fake_sink_validator());
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, EINVAL);
  EXPECT_NE(bad.error().message.find("log_level"), std::string::npos);
}

TEST(ConfigStore, NewerSchemaAfterRollbackUsesTheCopyKeptForOurVersion) {
  std::string path = test::scratch_dir("cfgver") + "/config.json";
  // A newer firmware (schema 2) wrote FILE and kept FILE.v1 for us; we were then rolled back.
  write_text(path, R"({"schema_version": 2, "tracker": {"fixed_point": false, "future_field": 1}})");
  write_text(path + ".v1", R"({"schema_version": 1, "tracker": {"fixed_point": true}})");
  auto l = load_config(path, test::fake_sink_validator());
  ASSERT_TRUE(l) << l.error().message;
  EXPECT_EQ(l->path, path + ".v1");
  EXPECT_TRUE(l->config.tracker.fixed_point);
  // Without that copy, the newer file is refused with a message naming the version, not misread.
  fs::remove(path + ".v1");
  auto r = load_config(path, test::fake_sink_validator());
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("newer than this firmware"), std::string::npos) << r.error().message;
}

TEST(ConfigStore, MigrationRefusesImpossibleVersions) {
  EXPECT_FALSE(migrate_config(json{{"schema_version", 0}}));
  EXPECT_FALSE(migrate_config(json{{"schema_version", "1"}}));
  EXPECT_FALSE(migrate_config(json{{"camera", json::object()}}));
  auto r = migrate_config(json{{"schema_version", kConfigSchemaVersion + 1}});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ENOTSUP);
  auto ok = migrate_config(json{{"schema_version", 1}});
  ASSERT_TRUE(ok);
  EXPECT_EQ((*ok)["schema_version"], kConfigSchemaVersion);
}

}  // namespace
}  // namespace facet::firmware
