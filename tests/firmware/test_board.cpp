// Board profiles: the shipped ones validate (with their default configs), bad profiles report each
// field, board folders are found, and the host board falls back from a webcam to the clip.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "facet/firmware/board.h"
#include "facet/firmware/config_store.h"
#include "facet/facet_version.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

namespace fs = std::filesystem;

const std::string kBoards = std::string(FACET_SOURCE_DIR) + "/board";

class ShippedBoard : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedBoard, ValidatesAndItsDefaultConfigToo) {
  auto b = load_board(kBoards + "/" + GetParam());
  ASSERT_TRUE(b) << b.error().message;
  EXPECT_EQ(b->name, GetParam());
  EXPECT_FALSE(b->camera_candidates.empty());
  EXPECT_EQ(b->device.usb_vid, 0x1209);
  EXPECT_EQ(b->device.usb_pid, 0x0001);
  EXPECT_FALSE(b->device.serial.empty());
  // The sink entries are checked structurally here; the registry checks their options in facetd.
  auto cfg = load_config(b->default_config, nullptr);
  ASSERT_TRUE(cfg) << cfg.error().message;
  EXPECT_EQ(cfg->config.board, GetParam());
}

INSTANTIATE_TEST_SUITE_P(All, ShippedBoard, ::testing::Values("host", "qemu", "rpi"));

TEST(Board, HostBoardSpecifics) {
  auto b = load_board(kBoards + "/host");
  ASSERT_TRUE(b);
  ASSERT_EQ(b->camera_candidates.size(), 2u);
  EXPECT_EQ(b->camera_candidates[0], "v4l2:/dev/video0");
  // {root} expands to the source tree holding board/.
  EXPECT_EQ(b->camera_candidates[1], "replay:" + fs::path(FACET_SOURCE_DIR).lexically_normal().string() +
                                         "/build/samples/franck.mp4");
  EXPECT_TRUE(b->udc.empty());
  EXPECT_FALSE(b->update.has_value());
  auto q = load_board(kBoards + "/qemu");
  ASSERT_TRUE(q);
  EXPECT_EQ(q->udc, "dummy_udc.0");
  ASSERT_TRUE(q->update.has_value());
  EXPECT_NE(q->update->slot_a, q->update->slot_b);
}

// The Pi's CSI camera is the Camera Module 3 (IMX708, 66° across its 16:9 sensor, docs/board-profile.md);
// its USB webcam and the other boards' cameras are unknown.
TEST(Board, CameraIntrinsicsPerCandidate) {
  auto rpi = load_board(kBoards + "/rpi");
  ASSERT_TRUE(rpi) << rpi.error().message;
  const tracker::CameraIntrinsics csi = board_camera_intrinsics(*rpi, "libcamera:");
  EXPECT_DOUBLE_EQ(csi.hfov_deg, 66);
  EXPECT_NEAR(csi.sensor_aspect, 16.0 / 9, 1e-3);
  EXPECT_FALSE(board_camera_intrinsics(*rpi, "v4l2:/dev/video0").known());
  for (const char* name : {"host", "qemu"}) {
    auto b = load_board(kBoards + "/" + name);
    ASSERT_TRUE(b) << b.error().message;
    for (const auto& c : b->camera_candidates) EXPECT_FALSE(board_camera_intrinsics(*b, c).known()) << name << " " << c;
  }
}

struct BadBoard {
  const char* name;
  const char* text;
  const char* path;
  const char* message;
};

// A minimal valid profile for folder "b"; each case breaks one thing.
#define BASE_FIELDS R"("schema_version": 1, "name": "b", "config": {"default": "/etc/passwd"}, "device": {"serial": "S"})"
const BadBoard kBadBoards[] = {
    {"no_camera", "{" BASE_FIELDS "}", "camera", "required field is missing"},
    {"empty_candidates", "{" BASE_FIELDS R"(, "camera": {"candidates": []}})", "camera.candidates", "non-empty"},
    {"bad_scheme", "{" BASE_FIELDS R"(, "camera": {"candidates": ["http://cam"]}})", "camera.candidates[0]",
     "unknown camera scheme"},
    {"name_mismatch", R"({"schema_version": 1, "name": "other", "camera": {"candidates": ["v4l2:/dev/video0"]},
        "config": {"default": "/etc/passwd"}, "device": {"serial": "S"}})", "name", "does not match its folder"},
    {"unknown_field", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"]}, "gpu": 1})", "gpu",
     "unknown field"},
    {"bad_vid", "{" R"("schema_version": 1, "name": "b", "config": {"default": "/etc/passwd"},
        "camera": {"candidates": ["v4l2:/dev/video0"]}, "device": {"serial": "S", "usb_vid": "12G9"}})",
     "device.usb_vid", "4 hex digits"},
    {"bad_key", "{" R"("schema_version": 1, "name": "b", "config": {"default": "/etc/passwd"},
        "camera": {"candidates": ["v4l2:/dev/video0"]}, "device": {"serial": "S", "trusted_keys": ["abcd"]}})",
     "device.trusted_keys[0]", "64 hex digits"},
    {"no_serial", "{" R"("schema_version": 1, "name": "b", "config": {"default": "/etc/passwd"},
        "camera": {"candidates": ["v4l2:/dev/video0"]}, "device": {}})", "device.serial", "required"},
    {"led_path", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"]}, "leds": {"status": "/tmp/x"}})",
     "leds.status", "not under /sys/class/leds/"},
    {"led_role", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"]}, "leds": {"blink": "/sys/class/leds/a"}})",
     "leds.blink", "unknown LED role"},
    {"same_slots", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"]},
        "update": {"slot_a": "/dev/a", "slot_b": "/dev/a", "boot_state": "/b"}})", "update.slot_b", "must differ"},
    {"slot_missing", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"]},
        "update": {"slot_a": "/dev/a", "slot_b": "/dev/b"}})", "update.boot_state", "required"},
    {"relative_drm", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"]}, "display": {"drm_card": "card0"}})",
     "display.drm_card", "absolute path"},
    {"missing_default_config", R"({"schema_version": 1, "name": "b", "camera": {"candidates": ["v4l2:/dev/video0"]},
        "config": {"default": "nosuch.json"}, "device": {"serial": "S"}})", "config.default", "does not exist"},
    {"intrinsics_not_a_candidate", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"],
        "intrinsics": {"libcamera:": {"hfov_deg": 66}}}})", "camera.intrinsics.libcamera:", "not one of camera.candidates"},
    {"intrinsics_no_hfov", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"],
        "intrinsics": {"v4l2:/dev/video0": {"sensor_aspect": 1.5}}}})", "camera.intrinsics.v4l2:/dev/video0.hfov_deg",
     "required"},
    {"intrinsics_hfov_range", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"],
        "intrinsics": {"v4l2:/dev/video0": {"hfov_deg": 0}}}})", "camera.intrinsics.v4l2:/dev/video0.hfov_deg",
     "out of range"},
    {"intrinsics_unknown_field", "{" BASE_FIELDS R"(, "camera": {"candidates": ["v4l2:/dev/video0"],
        "intrinsics": {"v4l2:/dev/video0": {"hfov_deg": 60, "focal": 500}}}})", "camera.intrinsics.v4l2:/dev/video0.focal",
     "unknown field"},
    {"bad_version", R"({"schema_version": 7, "name": "b", "camera": {"candidates": ["v4l2:/dev/video0"]},
        "config": {"default": "/etc/passwd"}, "device": {"serial": "S"}})", "schema_version", "out of range"},
};
#undef BASE_FIELDS

// Test names in ctest: the case name, not the struct's bytes.
void PrintTo(const BadBoard& c, std::ostream* os) { *os << c.name; }

class BadBoardTable : public ::testing::TestWithParam<BadBoard> {};

TEST_P(BadBoardTable, ReportsTheField) {
  const BadBoard& c = GetParam();
  std::string dir = test::scratch_dir("board") + "/b";
  Issues issues;
  EXPECT_FALSE(board_from_text(c.text, dir, issues));
  bool found = false;
  std::string all;
  for (const auto& i : issues) {
    all += "\n  " + i.to_string();
    found = found || (i.path == c.path && i.message.find(c.message) != std::string::npos);
  }
  EXPECT_TRUE(found) << "expected '" << c.path << ": ..." << c.message << "' among:" << all;
}

INSTANTIATE_TEST_SUITE_P(Table, BadBoardTable, ::testing::ValuesIn(kBadBoards),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Board, FindsBoardFolders) {
  auto d = find_board_dir("host", kBoards);
  ASSERT_TRUE(d) << d.error().message;
  EXPECT_TRUE(fs::exists(*d + "/board.json"));
  // Without --board-dir: the boards of the share folder, here this test's build tree's mirror of
  // the install tree, whose boards/ is a link into the source tree: the real folder comes back.
  auto host = find_board_dir("host", "");
  ASSERT_TRUE(host) << host.error().message;
  EXPECT_EQ(*host, fs::canonical(kBoards + "/host").string());
  // An installed share folder ($FACET_SHARE_DIR stands for <prefix>/share/facet).
  std::string share = test::scratch_dir("boardfind");
  fs::create_directories(share + "/boards/x");
  std::ofstream(share + "/boards/x/board.json") << "{}";
  setenv("FACET_SHARE_DIR", share.c_str(), 1);
  auto x = find_board_dir("x", "");
  auto gone = find_board_dir("host", "");
  unsetenv("FACET_SHARE_DIR");
  ASSERT_TRUE(x) << x.error().message;
  EXPECT_EQ(*x, fs::canonical(share + "/boards/x").string());
  ASSERT_FALSE(gone);
  EXPECT_NE(gone.error().message.find(share + "/boards/host"), std::string::npos) << gone.error().message;
  auto none = find_board_dir("nosuch", kBoards);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ENOENT);
  EXPECT_FALSE(find_board_dir("../etc", ""));
}

TEST(Board, PicksTheFirstPresentCamera) {
  std::string dir = test::scratch_dir("boardcam") + "/b";
  fs::create_directories(dir);
  std::string clip = dir + "/clip.y4m";
  std::ofstream(clip) << "x";
  std::string text = R"({"schema_version": 1, "name": "b", "config": {"default": "/etc/passwd"},
      "device": {"serial": "S"}, "camera": {"candidates": ["v4l2:/dev/facet-no-such-video", "replay:)" +
                     clip + R"("]}})";
  Issues issues;
  auto b = board_from_text(text, dir, issues);
  ASSERT_TRUE(b) << issues_error("board", issues).message;
  auto cam = pick_camera(*b);
  ASSERT_TRUE(cam) << cam.error().message;
  EXPECT_EQ(*cam, "replay:" + clip);
  b->camera_candidates.pop_back();
  auto none = pick_camera(*b);
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ENODEV);
}

}  // namespace
}  // namespace facet::firmware
