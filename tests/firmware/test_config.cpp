// Config validation: a table of bad files, each with the field path and message it must produce;
// every problem of a file is reported (not only the first); config requests cannot touch the
// read-only layer.

#include <gtest/gtest.h>

#include "facet/firmware/config.h"
#include "sink_validator_fixture.h"

namespace facet::firmware {
namespace {

struct BadCase {
  const char* name;
  const char* text;
  const char* path;     // expected field path of (one of) the issues
  const char* message;  // expected substring of that issue's message
};

const BadCase kBad[] = {
    {"not_json", "{ \"schema_version\": 1, ", "", "not valid JSON"},
    {"not_object", "[1, 2]", "", "must be a JSON object"},
    {"duplicate_key", R"({"schema_version": 1, "camera": {"uri": "auto", "uri": "v4l2:/dev/video1"}})", "camera.uri",
     "duplicate key"},
    {"missing_version", R"({"camera": {}})", "schema_version", "required field is missing"},
    {"version_type", R"({"schema_version": "1"})", "schema_version", "expected an integer"},
    {"unknown_top", R"({"schema_version": 1, "camrea": {}})", "camrea", "unknown field"},
    {"unknown_nested", R"({"schema_version": 1, "camera": {"url": "x:y"}})", "camera.url", "unknown field"},
    {"camera_not_object", R"({"schema_version": 1, "camera": "v4l2:/dev/video0"})", "camera", "expected an object"},
    {"camera_uri_empty", R"({"schema_version": 1, "camera": {"uri": ""}})", "camera.uri", "must not be empty"},
    {"camera_uri_no_scheme", R"({"schema_version": 1, "camera": {"uri": "/dev/video0"}})", "camera.uri",
     "not a camera URI"},
    {"timeout_range", R"({"schema_version": 1, "camera": {"timeout_ms": 5}})", "camera.timeout_ms",
     "5 is out of range [10, 10000]"},
    {"timeout_float", R"({"schema_version": 1, "camera": {"timeout_ms": 12.5}})", "camera.timeout_ms",
     "expected an integer"},
    {"reopen_order", R"({"schema_version": 1, "camera": {"reopen": {"initial_ms": 500, "max_ms": 100}}})",
     "camera.reopen.max_ms", "below initial_ms"},
    {"hfov_range", R"({"schema_version": 1, "camera": {"hfov_deg": 200}})", "camera.hfov_deg", "out of range"},
    {"hfov_tiny", R"({"schema_version": 1, "camera": {"hfov_deg": 0.5}})", "camera.hfov_deg", "below 1"},
    {"hfov_text", R"({"schema_version": 1, "camera": {"hfov_deg": "wide"}})", "camera.hfov_deg", "number"},
    {"aspect_without_hfov", R"({"schema_version": 1, "camera": {"sensor_aspect": 1.5}})", "camera.sensor_aspect",
     "needs camera.hfov_deg"},
    {"reopen_negative", R"({"schema_version": 1, "camera": {"reopen": {"max_attempts": -1}}})",
     "camera.reopen.max_attempts", "out of range"},
    {"tracker_bool", R"({"schema_version": 1, "tracker": {"fixed_point": "yes"}})", "tracker.fixed_point",
     "expected true or false"},
    {"tracker_mirror_bool", R"({"schema_version": 1, "tracker": {"mirror_tracking": "on"}})", "tracker.mirror_tracking",
     "expected true or false"},
    // Test-time mirroring is tracker.mirror_tracking; the user's left/right swap is each sink's mirror.
    {"tracker_mirror_renamed", R"({"schema_version": 1, "tracker": {"mirror": false}})", "tracker.mirror",
     "unknown field"},
    {"tracker_rest_bool", R"({"schema_version": 1, "tracker": {"relative_to_rest": 0}})", "tracker.relative_to_rest",
     "expected true or false"},
    {"tracker_tracking_model_string", R"({"schema_version": 1, "tracker": {"tracking_model": false}})",
     "tracker.tracking_model", "expected a string"},
    {"sinks_array", R"({"schema_version": 1, "sinks": ["file"]})", "sinks", "expected an object"},
    {"sink_bad_name", R"({"schema_version": 1, "sinks": {"File Sink": {}}})", "sinks.File Sink", "sink name"},
    {"sink_not_object", R"({"schema_version": 1, "sinks": {"file": true}})", "sinks.file", "expected an object"},
    {"sink_queue_range", R"({"schema_version": 1, "sinks": {"file": {"queue_depth": 0, "path": "a"}}})",
     "sinks.file.queue_depth", "out of range [1, 64]"},
    {"sink_enabled_type", R"({"schema_version": 1, "sinks": {"file": {"enabled": 1, "path": "a"}}})",
     "sinks.file.enabled", "expected true or false"},
    {"sink_unknown", R"({"schema_version": 1, "sinks": {"nosuch": {}}})", "sinks.nosuch", "unknown sink"},
    {"sink_option_from_registry", R"({"schema_version": 1, "sinks": {"file": {"path": 7}}})", "sinks.file.path",
     "expected a string"},
    {"controls_mirror_is_per_sink", R"({"schema_version": 1, "controls": {"mirror": true}})", "controls.mirror",
     "unknown field"},
    {"controls_recenter_enum", R"({"schema_version": 1, "controls": {"recenter": "always"}})", "controls.recenter",
     "'always' is not one of off, first_tracked"},
    {"gain_name", R"({"schema_version": 1, "controls": {"gain": {"jawopen": 1.5}}})", "controls.gain.jawopen",
     "not an ARKit blendshape name"},
    {"gain_range", R"({"schema_version": 1, "controls": {"gain": {"jawOpen": 11}}})", "controls.gain.jawOpen",
     "out of range [0, 10]"},
    {"smoothing_cutoff", R"({"schema_version": 1, "controls": {"smoothing": {"min_cutoff_hz": 0}}})",
     "controls.smoothing.min_cutoff_hz", "out of range"},
    {"smoothing_unknown", R"({"schema_version": 1, "controls": {"smoothing": {"alpha": 0.5}}})",
     "controls.smoothing.alpha", "unknown field"},
    {"rt_priority", R"({"schema_version": 1, "realtime": {"priority": 100}})", "realtime.priority",
     "100 is out of range [1, 99]"},
    {"rt_cpu", R"({"schema_version": 1, "realtime": {"tracker_cpu": -2}})", "realtime.tracker_cpu", "out of range"},
    {"usb_power", R"({"schema_version": 1, "usb": {"max_power_ma": 900}})", "usb.max_power_ma",
     "900 is out of range [2, 500]"},
    {"usb_unknown", R"({"schema_version": 1, "usb": {"uvc": true}})", "usb.uvc", "unknown field"},
    {"usb_dhcp_needs_ncm", R"({"schema_version": 1, "usb": {"ncm": false, "dhcp": true}})", "usb.dhcp",
     "needs usb.ncm"},
    {"log_level", R"({"schema_version": 1, "log_level": "verbose"})", "log_level", "not one of error, warn"},
    {"status_interval", R"({"schema_version": 1, "status_interval_ms": 10})", "status_interval_ms", "out of range"},
    {"read_only_field", R"({"schema_version": 1, "device": {"serial": "X"}})", "device", "read-only board/device"},
    {"board_type", R"({"schema_version": 1, "board": 3})", "board", "expected a string"},
};

// Test names in ctest: the case name, not the struct's bytes.
void PrintTo(const BadCase& c, std::ostream* os) { *os << c.name; }

class BadConfig : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadConfig, ReportsTheFieldAndWhy) {
  const BadCase& c = GetParam();
  Issues issues;
  auto cfg = config_from_text(c.text, issues, test::fake_sink_validator());
  EXPECT_FALSE(cfg.has_value());
  bool found = false;
  std::string all;
  for (const auto& i : issues) {
    all += "\n  " + i.to_string();
    found = found || (i.path == c.path && i.message.find(c.message) != std::string::npos);
  }
  EXPECT_TRUE(found) << "expected '" << c.path << ": ..." << c.message << "...' among:" << all;
}

INSTANTIATE_TEST_SUITE_P(Table, BadConfig, ::testing::ValuesIn(kBad),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Config, ReportsEveryIssueNotOnlyTheFirst) {
  const char* text = R"({
    "schema_version": 1,
    "camera": {"uri": "", "timeout_ms": 0, "bogus": 1},
    "controls": {"mirror": 3, "gain": {"nope": 1}},
    "sinks": {"file": {"path": 1}},
    "log_level": "loud"
  })";
  Issues issues;
  EXPECT_FALSE(config_from_text(text, issues, test::fake_sink_validator()));
  std::set<std::string> paths;
  for (const auto& i : issues) paths.insert(i.path);
  for (const char* p : {"camera.uri", "camera.timeout_ms", "camera.bogus", "controls.mirror", "controls.gain.nope",
                        "sinks.file.path", "log_level"}) {
    EXPECT_TRUE(paths.count(p)) << "missing issue for " << p;
  }
  EXPECT_EQ(issues.size(), 7u);
}

TEST(Config, GoodFileGivesValuesAndDefaults) {
  const char* text = R"({
    "schema_version": 1, "board": "host",
    "camera": {"uri": "replay:x.y4m?pace=fast", "reopen": {"initial_ms": 50, "max_ms": 800}},
    "sinks": {"file": {"path": "out/r.jsonl", "queue_depth": 8}, "vmc": {"enabled": false, "port": 39539}},
    "controls": {"recenter": "first_tracked", "gain": {"jawOpen": 1.5},
                 "smoothing": {"min_cutoff_hz": 2.0, "beta": 0.1}},
    "realtime": {"sched_fifo": true, "priority": 20, "tracker_cpu": 1},
    "tracker": {"mirror_tracking": false, "relative_to_rest": false, "tracking_model": "none"},
    "usb": {"enabled": true, "ncm": false, "dhcp": false},
    "log_level": "debug"
  })";
  Issues issues;
  auto cfg = config_from_text(text, issues, test::fake_sink_validator());
  ASSERT_TRUE(cfg) << issues_error("cfg", issues).message;
  EXPECT_EQ(cfg->board, "host");
  EXPECT_EQ(cfg->camera.uri, "replay:x.y4m?pace=fast");
  EXPECT_EQ(cfg->camera.timeout_ms, 200);  // default
  EXPECT_EQ(cfg->camera.reopen.initial_ms, 50);
  EXPECT_EQ(cfg->camera.reopen.max_ms, 800);
  EXPECT_FALSE(cfg->camera.intrinsics.known());  // default: unknown (the board's, else DEM estimates f)
  ASSERT_EQ(cfg->sinks.size(), 2u);
  EXPECT_EQ(cfg->sinks[0].name, "file");
  EXPECT_EQ(cfg->sinks[0].queue_depth, 8);
  EXPECT_FALSE(cfg->sinks[0].options.contains("queue_depth"));  // firmware keys are not the sink's
  EXPECT_EQ(cfg->sinks[0].options["path"], "out/r.jsonl");
  EXPECT_FALSE(cfg->sinks[1].enabled);
  EXPECT_EQ(cfg->controls.recenter, RecenterMode::kFirstTracked);
  EXPECT_FLOAT_EQ(cfg->controls.gain[size_t(tracker::arkit_index("jawOpen"))], 1.5f);
  EXPECT_FLOAT_EQ(cfg->controls.gain[0], 1.0f);
  EXPECT_DOUBLE_EQ(cfg->controls.smoothing.min_cutoff_hz, 2.0);
  EXPECT_DOUBLE_EQ(cfg->controls.smoothing.d_cutoff_hz, 1.0);
  EXPECT_TRUE(cfg->realtime.sched_fifo);
  EXPECT_EQ(cfg->realtime.tracker_cpu, 1);
  EXPECT_EQ(cfg->realtime.capture_cpu, -1);
  EXPECT_EQ(cfg->log_level, LogLevel::kDebug);
  EXPECT_FALSE(cfg->tracker.mirror_tracking);
  EXPECT_FALSE(cfg->tracker.relative_to_rest);
  EXPECT_EQ(cfg->tracker.tracking_regressor_path, "none");
  EXPECT_EQ(cfg->tracker.regressor_path, "");  // default
  EXPECT_TRUE(cfg->tracker.fixed_point);  // default
  EXPECT_TRUE(cfg->usb.enabled);
  EXPECT_FALSE(cfg->usb.ncm);
  EXPECT_TRUE(cfg->usb.hid);  // default
  EXPECT_EQ(cfg->usb.max_power_ma, 250);
}

TEST(Config, AKnownWebcamsFieldOfView) {
  Issues issues;
  auto cfg = config_from_text(R"({"schema_version": 1, "camera": {"hfov_deg": 70.5, "sensor_aspect": 1.7778}})", issues,
                              test::fake_sink_validator());
  ASSERT_TRUE(cfg) << issues_error("cfg", issues).message;
  EXPECT_DOUBLE_EQ(cfg->camera.intrinsics.hfov_deg, 70.5);
  EXPECT_DOUBLE_EQ(cfg->camera.intrinsics.sensor_aspect, 1.7778);
}

TEST(ConfigRequest, MergesAPatchAndValidatesTheResult) {
  nlohmann::json cur = {{"schema_version", 1}, {"controls", {{"recenter", "off"}}}};
  auto next = apply_config_request(cur, {{"controls", {{"recenter", "first_tracked"}}}}, test::fake_sink_validator());
  ASSERT_TRUE(next) << next.error().message;
  EXPECT_EQ((*next)["controls"]["recenter"], "first_tracked");
  auto bad = apply_config_request(cur, {{"controls", {{"recenter", 5}}}}, test::fake_sink_validator());
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, EINVAL);
  EXPECT_NE(bad.error().message.find("controls.recenter"), std::string::npos);
}

TEST(ConfigRequest, CannotChangeTheReadOnlyLayer) {
  nlohmann::json cur = {{"schema_version", 1}};
  for (const char* key : {"device", "trusted_keys", "serial", "schema_version"}) {
    auto r = apply_config_request(cur, {{key, "x"}}, test::fake_sink_validator());
    ASSERT_FALSE(r) << key;
    EXPECT_EQ(r.error().code, EPERM) << key;
    EXPECT_NE(r.error().message.find(key), std::string::npos) << r.error().message;
  }
}

}  // namespace
}  // namespace facet::firmware
