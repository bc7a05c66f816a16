// The per-user mode's stored user file (user_file.h): round trip, every refusal named (truncated,
// corrupt, wrong version, bad magic, malformed fields), the users folder (save, list, delete) and
// the config's `user` field.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "facet/firmware/config.h"
#include "facet/firmware/user_file.h"
#include "sink_validator_fixture.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

namespace fs = std::filesystem;

UserFile sample(const std::string& name = "alice") {
  UserFile u;
  u.name = name;
  for (int k = 0; k < 20; ++k) u.identity.push_back(0.1 * k - 0.7);
  u.focal_px = 612.5, u.width = 640, u.height = 480, u.created_unix_s = 1766600000, u.captured_frames = 59;
  u.fit_residual_pct = 1.8, u.check_nme_user_pct = 2.1, u.check_nme_generic_pct = 2.6;
  for (int i = 0; i < 1000; ++i) u.cascade.push_back(uint8_t(i * 7));
  for (int j = 0; j < 3; ++j) {
    u.start_shapes.emplace_back(136);
    for (int c = 0; c < 136; ++c) u.start_shapes.back()[size_t(c)] = float(100 + j * 3 + c * 0.5);
  }
  return u;
}

std::string message(const Result<UserFile>& r) { return r ? "" : r.error().message; }

TEST(UserFile, RoundTripsEveryField) {
  const UserFile u = sample();
  auto d = decode_user_file(encode_user_file(u), "mem");
  ASSERT_TRUE(d) << message(d);
  EXPECT_EQ(d->name, u.name);
  EXPECT_EQ(d->identity, u.identity);
  EXPECT_EQ(d->focal_px, u.focal_px);
  EXPECT_EQ(d->width, u.width);
  EXPECT_EQ(d->height, u.height);
  EXPECT_EQ(d->created_unix_s, u.created_unix_s);
  EXPECT_EQ(d->captured_frames, u.captured_frames);
  EXPECT_EQ(d->fit_residual_pct, u.fit_residual_pct);
  EXPECT_EQ(d->check_nme_user_pct, u.check_nme_user_pct);
  EXPECT_EQ(d->check_nme_generic_pct, u.check_nme_generic_pct);
  EXPECT_EQ(d->cascade, u.cascade);
  EXPECT_EQ(d->start_shapes, u.start_shapes);
}

// A version-1 file (before the start shapes) still loads, with none.
TEST(UserFile, VersionOneStillLoadsWithoutStartShapes) {
  const UserFile u = sample();
  const auto bytes = encode_user_file(u, 1);
  EXPECT_EQ(bytes[8], 1);
  auto d = decode_user_file(bytes, "v1");
  ASSERT_TRUE(d) << message(d);
  EXPECT_EQ(d->cascade, u.cascade);
  EXPECT_EQ(d->identity, u.identity);
  EXPECT_TRUE(d->start_shapes.empty());
  EXPECT_LT(bytes.size(), encode_user_file(u).size());
}

TEST(UserFile, EveryTruncationIsRefusedNamingIt) {
  const auto bytes = encode_user_file(sample());
  for (size_t n = 0; n < bytes.size(); n += (n < 80 ? 1 : 97)) {
    auto d = decode_user_file(std::vector<uint8_t>(bytes.begin(), bytes.begin() + long(n)), "f");
    ASSERT_FALSE(d) << n;
    EXPECT_NE(message(d).find("truncated"), std::string::npos) << n << ": " << message(d);
  }
}

TEST(UserFile, AnyFlippedByteIsRefused) {
  const auto bytes = encode_user_file(sample());
  for (size_t i = 0; i < bytes.size(); i += (i < 80 ? 1 : 53)) {
    auto b = bytes;
    b[i] ^= 0x10;
    auto d = decode_user_file(b, "f");
    ASSERT_FALSE(d) << "byte " << i;
    if (i >= 64) {
      EXPECT_NE(message(d).find("checksum mismatch"), std::string::npos) << i << ": " << message(d);
    }
  }
}

TEST(UserFile, WrongVersionAndMagicAreNamed) {
  auto b = encode_user_file(sample());
  b[8] = 3;  // version 3
  auto d = decode_user_file(b, "f");
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, ENOTSUP);
  EXPECT_NE(message(d).find("version 3, this firmware reads versions 1 to 2"), std::string::npos) << message(d);
  b = encode_user_file(sample());
  b[0] = 'X';
  d = decode_user_file(b, "f");
  ASSERT_FALSE(d);
  EXPECT_NE(message(d).find("bad magic"), std::string::npos) << message(d);
}

TEST(UserFile, MalformedFieldsAreNamedEvenWithAGoodChecksum) {
  UserFile u = sample();
  u.focal_px = -1;
  auto d = decode_user_file(encode_user_file(u), "f");
  ASSERT_FALSE(d);
  EXPECT_NE(message(d).find("focal_px"), std::string::npos) << message(d);
  u = sample();
  u.identity.clear();
  d = decode_user_file(encode_user_file(u), "f");
  ASSERT_FALSE(d);
  EXPECT_NE(message(d).find("identity modes"), std::string::npos) << message(d);
  u = sample();
  u.cascade.clear();
  d = decode_user_file(encode_user_file(u), "f");
  ASSERT_FALSE(d);
  EXPECT_NE(message(d).find("cascade is empty"), std::string::npos) << message(d);
  u = sample("../etc");
  d = decode_user_file(encode_user_file(u), "f");
  ASSERT_FALSE(d);
  EXPECT_NE(message(d).find("user name"), std::string::npos) << message(d);
}

TEST(UserFile, FolderSavesListsAndDeletes) {
  const std::string dir = test::scratch_dir("users") + "/users";  // created by the first save
  EXPECT_TRUE(list_users(dir).empty());
  ASSERT_TRUE(save_user_file(dir, sample("alice")));
  UserFile bob = sample("bob");
  bob.captured_frames = 40;
  ASSERT_TRUE(save_user_file(dir, bob));
  EXPECT_FALSE(fs::exists(user_file_path(dir, "bob") + ".tmp"));
  auto l = load_user_file(user_file_path(dir, "bob"));
  ASSERT_TRUE(l) << message(l);
  EXPECT_EQ(l->captured_frames, 40u);
  // A bad name is refused before anything is touched.
  EXPECT_FALSE(save_user_file(dir, sample("no/slash")));
  // A corrupt file is listed with its problem, the good ones as ok.
  std::ofstream(user_file_path(dir, "carol"), std::ios::binary) << "FACETUSR short";
  auto users = list_users(dir);
  ASSERT_EQ(users.size(), 3u);
  EXPECT_EQ(users[0].name, "alice");
  EXPECT_TRUE(users[0].problem.empty()) << users[0].problem;
  EXPECT_EQ(users[2].name, "carol");
  EXPECT_NE(users[2].problem.find("truncated"), std::string::npos) << users[2].problem;
  ASSERT_TRUE(delete_user(dir, "carol"));
  auto gone = delete_user(dir, "carol");
  ASSERT_FALSE(gone);
  EXPECT_EQ(gone.error().code, ENOENT);
  EXPECT_EQ(list_users(dir).size(), 2u);
}

TEST(UserFile, ConfigSelectsAUserByAValidName) {
  Issues issues;
  auto c = config_from_json({{"schema_version", 1}, {"user", "alice"}}, issues, test::fake_sink_validator());
  ASSERT_TRUE(c);
  EXPECT_EQ(c->user, "alice");
  auto none = config_from_json({{"schema_version", 1}}, issues, test::fake_sink_validator());
  ASSERT_TRUE(none);
  EXPECT_EQ(none->user, "");  // nobody selected: the generic model
  issues.clear();
  EXPECT_FALSE(config_from_json({{"schema_version", 1}, {"user", "../x"}}, issues, test::fake_sink_validator()));
  ASSERT_EQ(issues.size(), 1u);
  EXPECT_EQ(issues[0].path, "user");
  // Over the control channel (facetctl config set): a merge patch.
  auto next = apply_config_request({{"schema_version", 1}}, {{"user", "bob"}}, test::fake_sink_validator());
  ASSERT_TRUE(next);
  EXPECT_EQ((*next)["user"], "bob");
}

}  // namespace
}  // namespace facet::firmware
