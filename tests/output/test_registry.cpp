// Registry and option validation: every bad option is refused with an error naming its field.
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "facet/output/sink.h"

using namespace facet;
using namespace facet::output;
using nlohmann::json;

namespace {

// The built-in sinks, registered before any test runs.
const bool kRegistered = (register_builtin_sinks(), true);

std::string error_of(const std::string& sink, const json& options) {
  auto s = create_sink(sink, options);
  if (s) return "";
  EXPECT_EQ(s.error().code, EINVAL) << s.error().message;
  return s.error().message;
}

}  // namespace

TEST(Registry, UnknownSinkIsENOENT) {
  auto s = create_sink("no-such-sink", json::object());
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ENOENT);
  EXPECT_NE(s.error().message.find("no-such-sink"), std::string::npos);
}

TEST(Registry, CustomFactoryIsUsed) {
  int calls = 0;
  register_sink("test-custom", [&](const json&) -> Result<std::unique_ptr<Sink>> {
    ++calls;
    return fail(EINVAL, "sinks.test-custom.x: refused");
  });
  auto names = sink_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "test-custom"), names.end());
  EXPECT_FALSE(create_sink("test-custom", json::object()));
  EXPECT_EQ(calls, 1);
}

TEST(Registry, BuiltinsAreRegistered) {
  auto names = sink_names();
  for (const char* n : {"file", "hid", "vmc", "osf", "ifm", "opentrack"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
}

TEST(Options, HidDefaultsAreAccepted) {
  EXPECT_TRUE(create_sink("hid", json::object()));
  EXPECT_TRUE(create_sink("hid", json(nullptr)));
}

TEST(Options, HidBadFieldsNameTheField) {
  struct Case {
    json options;
    std::string expect;
  };
  const Case cases[] = {
      {{{"path", 5}}, "sinks.hid.path: expected a string"},
      {{{"path", ""}}, "sinks.hid.path: must not be empty"},
      {{{"report", "video"}}, "sinks.hid.report: 'video' is not one of"},
      {{{"mirror", "yes"}}, "sinks.hid.mirror: expected true or false"},
      {{{"bogus", 1}}, "sinks.hid.bogus: unknown field"},
      {json::array({1, 2}), "sinks.hid: options must be a JSON object"},
  };
  for (const auto& c : cases) {
    std::string e = error_of("hid", c.options);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "options " << c.options.dump() << " gave '" << e << "'";
  }
}
