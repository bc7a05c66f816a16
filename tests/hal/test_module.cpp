// Loadable modules (facet/hal/module.h): a missing module or entry point is an Error naming it,
// and the replay camera's video path names the media module when it cannot be loaded, while a
// .y4m replays without it.

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "facet/hal/camera.h"
#include "facet/hal/module.h"
#include "test_data.h"

namespace facet::hal {
namespace {

// Sets FACET_MODULE_DIR for one scope.
struct ModuleDir {
  explicit ModuleDir(const std::string& dir) { setenv("FACET_MODULE_DIR", dir.c_str(), 1); }
  ~ModuleDir() { unsetenv("FACET_MODULE_DIR"); }
};

TEST(Module, AMissingModuleIsENOENTNamingItAndTheFolder) {
  auto sym = module_symbol("facet_no_such_module", "entry");
  ASSERT_FALSE(sym);
  EXPECT_EQ(sym.error().code, ENOENT);
  EXPECT_NE(sym.error().message.find("libfacet_no_such_module.so"), std::string::npos) << sym.error().message;
  EXPECT_NE(sym.error().message.find(module_dir()), std::string::npos) << sym.error().message;
}

TEST(Module, TheMediaModuleIsFoundBesideTheExecutableAndChecksItsEntryPoint) {
  auto sym = module_symbol("facet_hal_media", "facet_hal_media_api");
  ASSERT_TRUE(sym) << sym.error().to_string();
  EXPECT_NE(*sym, nullptr);
  auto again = module_symbol("facet_hal_media", "facet_hal_media_api");
  ASSERT_TRUE(again);
  EXPECT_EQ(*again, *sym);
  auto none = module_symbol("facet_hal_media", "no_such_entry");
  ASSERT_FALSE(none);
  EXPECT_EQ(none.error().code, ENOEXEC);
  EXPECT_NE(none.error().message.find("no_such_entry"), std::string::npos) << none.error().message;
}

TEST(Module, WithoutTheMediaModuleAVideoIsRefusedNamingItAndAY4mStillReplays) {
  const std::string dir = test::scratch_dir("module_none");
  const std::string video = dir + "/clip.mp4";
  std::ofstream(video, std::ios::binary) << "not decoded: the module is absent";
  const std::string y4m = test::write_mono_y4m(dir + "/clip.y4m", 16, 8, 3);
  ModuleDir empty(dir);
  EXPECT_EQ(module_dir(), dir);
  auto cam = open_camera("replay:" + video);
  ASSERT_FALSE(cam);
  EXPECT_EQ(cam.error().code, ENOENT);
  EXPECT_NE(cam.error().message.find("libfacet_hal_media.so"), std::string::npos) << cam.error().message;
  EXPECT_NE(cam.error().message.find(video), std::string::npos) << cam.error().message;
  auto folder = open_camera("replay:" + dir + "/");
  ASSERT_FALSE(folder);
  EXPECT_NE(folder.error().message.find("libfacet_hal_media.so"), std::string::npos) << folder.error().message;
  auto mono = open_camera("replay:" + y4m + "?pace=fast");
  ASSERT_TRUE(mono) << mono.error().to_string();
  ASSERT_TRUE((*mono)->start());
  auto f = (*mono)->next(std::chrono::milliseconds(100));
  ASSERT_TRUE(f) << f.error().to_string();
  EXPECT_EQ((*f)->luma.width, 16);
}

}  // namespace
}  // namespace facet::hal
