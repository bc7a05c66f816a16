#include <gtest/gtest.h>

#include "facet/hal/uri.h"

namespace facet::hal {
namespace {

TEST(Uri, SchemePathQuery) {
  auto u = parse_uri("replay:/tmp/a b.mp4?fps=24&loop=1&pace=fast");
  ASSERT_TRUE(u) << u.error().to_string();
  EXPECT_EQ(u->scheme, "replay");
  EXPECT_EQ(u->path, "/tmp/a b.mp4");
  EXPECT_EQ(u->get("pace", ""), "fast");
  EXPECT_EQ(*u->get_int("loop", 0, 0, 1), 1);
  EXPECT_DOUBLE_EQ(*u->get_double("fps", 0, 0, 1000), 24.0);
  EXPECT_EQ(*u->get_int("drop", 5, 0, 10), 5);  // absent -> fallback
}

TEST(Uri, EmptyPathAllowed) {
  auto u = parse_uri("libcamera:");
  ASSERT_TRUE(u);
  EXPECT_EQ(u->scheme, "libcamera");
  EXPECT_TRUE(u->path.empty());
}

TEST(Uri, Errors) {
  EXPECT_FALSE(parse_uri("no-scheme"));
  EXPECT_FALSE(parse_uri(":path"));
  EXPECT_FALSE(parse_uri("replay:x?fps=1&fps=2"));
  auto u = parse_uri("replay:x?fps=abc&drop=99");
  ASSERT_TRUE(u);
  auto fps = u->get_double("fps", 0, 0, 1000);
  ASSERT_FALSE(fps);
  EXPECT_NE(fps.error().message.find("fps"), std::string::npos);
  auto drop = u->get_int("drop", 0, 0, 10);
  ASSERT_FALSE(drop);
  EXPECT_EQ(drop.error().code, ERANGE);
  auto keys = u->check_keys({"fps"});
  ASSERT_FALSE(keys);
  EXPECT_NE(keys.error().message.find("'drop'"), std::string::npos);
}

}  // namespace
}  // namespace facet::hal
