// The file sink when the disk fills up or the process restarts: only whole JSON lines ever reach
// the file, write errors are reported (never lost), and a restart keeps the previous run's files.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "facet/output/sink.h"
#include "facet/output/video_writer.h"
#include "pose_fixtures.h"
#include "test_data.h"

using namespace facet;
using namespace facet::output;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const bool kRegistered = (register_builtin_sinks(), true);

// Limits the size of files this process writes (RLIMIT_FSIZE) for the scope; writes beyond it are
// short or fail with EFBIG (SIGXFSZ is ignored meanwhile), as on a full disk.
class FileSizeLimit {
 public:
  explicit FileSizeLimit(rlim_t bytes) {
    getrlimit(RLIMIT_FSIZE, &old_);
    old_handler_ = signal(SIGXFSZ, SIG_IGN);
    rlimit r = old_;
    r.rlim_cur = bytes;
    setrlimit(RLIMIT_FSIZE, &r);
  }
  ~FileSizeLimit() {
    setrlimit(RLIMIT_FSIZE, &old_);
    signal(SIGXFSZ, old_handler_);
  }

 private:
  rlimit old_{};
  sighandler_t old_handler_;
};

std::vector<std::string> lines_of(const std::string& path, bool* ends_with_newline) {
  std::ifstream in(path, std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  *ends_with_newline = all.empty() || all.back() == '\n';
  std::vector<std::string> out;
  size_t start = 0;
  for (size_t p; (p = all.find('\n', start)) != std::string::npos; start = p + 1) out.push_back(all.substr(start, p - start));
  if (start < all.size()) out.push_back(all.substr(start));
  return out;
}

}  // namespace

TEST(FileSinkRobustness, AFullDiskLeavesOnlyWholeLinesAndIsAnError) {
  std::string dir = test::scratch_dir("file_full");
  const std::string path = dir + "/r.jsonl";
  auto s = create_sink("file", {{"jsonl", path}, {"video", ""}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  const tracker::TrackResult r = test::golden_result();
  ASSERT_TRUE((*s)->publish(r, nullptr));
  const auto one_line = fs::file_size(path);
  int failures = 0;
  {
    FileSizeLimit limit(rlim_t(one_line * 2 + one_line / 2));  // room for two and a half lines
    for (int i = 0; i < 3; ++i) {  // the second and third do not fit
      auto p = (*s)->publish(r, nullptr);
      if (!p) {
        ++failures;
        EXPECT_NE(p.error().message.find(path), std::string::npos) << p.error().message;
      }
    }
  }
  (*s)->close();
  EXPECT_EQ(failures, 2);
  EXPECT_EQ((*s)->counters().errors, 2u);
  bool newline = false;
  auto lines = lines_of(path, &newline);
  EXPECT_TRUE(newline) << "the file ends inside a line";
  EXPECT_EQ(lines.size(), 2u);
  for (const auto& l : lines) EXPECT_TRUE(json::accept(l));
}

TEST(FileSinkRobustness, VideoWriteFailureIsReportedOnceAndTheLinesGoOn) {
  std::string dir = test::scratch_dir("file_vfull");
  fs::create_symlink("/dev/full", dir + "/o.mp4");
  auto s = create_sink("file", {{"jsonl", dir + "/r.jsonl"}, {"video", dir + "/o.mp4"}});
  ASSERT_TRUE(s) << s.error().message;
  ASSERT_TRUE((*s)->open());
  auto f = std::make_shared<hal::Frame>();
  auto storage = std::make_shared<hal::HeapStorage>(64 * 48);
  std::memset(storage->bytes.get(), 80, 64 * 48);
  f->luma = {storage->bytes.get(), 64, 48, 64};
  f->storage = storage;
  int failures = 0;
  for (int i = 0; i < 5; ++i) {
    auto p = (*s)->publish(test::golden_result(), f);
    if (!p) {
      ++failures;
      EXPECT_EQ(p.error().code, ENOSPC) << p.error().message;
      EXPECT_NE(p.error().message.find("o.mp4"), std::string::npos) << p.error().message;
    }
  }
  (*s)->close();
  EXPECT_EQ(failures, 1);
  EXPECT_EQ((*s)->counters().errors, 1u);
  bool newline = false;
  EXPECT_EQ(lines_of(dir + "/r.jsonl", &newline).size(), 5u);
}

// The encoder and the PNG writer live in the loadable module facet_output_media: without it a
// video or PNG is refused naming the module (the extension check needs no module), and with it a
// PNG is written with its rows as given.
TEST(FileSinkRobustness, VideoAndPngNameTheMediaModuleWhenItIsAbsent) {
  std::string dir = test::scratch_dir("file_media");
  std::vector<uint8_t> bgr(size_t(8) * 4 * 3, 7);
  {
    setenv("FACET_MODULE_DIR", dir.c_str(), 1);
    VideoWriter w;
    auto bad = w.open(dir + "/o.webm", 8, 4, 30);
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().code, EINVAL);
    auto absent = w.open(dir + "/o.mp4", 8, 4, 30);
    ASSERT_FALSE(absent);
    EXPECT_EQ(absent.error().code, ENOENT);
    EXPECT_NE(absent.error().message.find("libfacet_output_media.so"), std::string::npos) << absent.error().message;
    EXPECT_NE(absent.error().message.find(dir + "/o.mp4"), std::string::npos) << absent.error().message;
    EXPECT_FALSE(w.is_open());
    EXPECT_EQ(w.frames(), 0);
    EXPECT_FALSE(w.write(bgr.data(), 8, 4, 24));
    EXPECT_TRUE(w.close());
    auto png = write_png(dir + "/f.png", bgr.data(), 8, 4, 24);
    ASSERT_FALSE(png);
    EXPECT_NE(png.error().message.find("libfacet_output_media.so"), std::string::npos) << png.error().message;
    unsetenv("FACET_MODULE_DIR");
  }
  ASSERT_TRUE(write_png(dir + "/f.png", bgr.data(), 8, 4, 24));
  std::ifstream in(dir + "/f.png", std::ios::binary);
  char magic[8] = {};
  ASSERT_TRUE(in.read(magic, 8));
  EXPECT_EQ(std::memcmp(magic, "\x89PNG\r\n\x1a\n", 8), 0);
  EXPECT_FALSE(write_png(dir + "/no_such_dir/f.png", bgr.data(), 8, 4, 24));
}

TEST(FileSinkRobustness, VideoWriterChecksItsCloseAndRefusesUnknownExtensions) {
  std::string dir = test::scratch_dir("file_vw");
  VideoWriter w;
  auto bad = w.open(dir + "/o.webm", 64, 48, 30);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("unsupported extension"), std::string::npos);
  auto opt = create_sink("file", {{"video", dir + "/o.gif"}});
  ASSERT_FALSE(opt);
  EXPECT_NE(opt.error().message.find("sinks.file.video"), std::string::npos) << opt.error().message;
  // An odd size is rounded up to even and each of mp4, mkv, avi is written and closed cleanly.
  std::vector<uint8_t> bgr(size_t(33) * 17 * 3, 100);
  for (const char* ext : {".mp4", ".mkv", ".avi"}) {
    SCOPED_TRACE(ext);
    VideoWriter v;
    ASSERT_TRUE(v.open(dir + "/v" + ext, 33, 17, 12.5));
    for (int i = 0; i < 5; ++i) ASSERT_TRUE(v.write(bgr.data(), 33, 17, 33 * 3));
    EXPECT_EQ(v.frames(), 5);
    EXPECT_TRUE(v.close());
    EXPECT_FALSE(v.is_open());
    EXPECT_GT(fs::file_size(dir + "/v" + ext), 0u);
  }
}

TEST(FileSinkRobustness, ARestartRotatesThePreviousRunsFiles) {
  std::string dir = test::scratch_dir("file_rotate");
  const json o = {{"jsonl", dir + "/r.jsonl"}, {"video", ""}, {"keep_runs", 2}};
  for (int run = 1; run <= 4; ++run) {
    auto s = create_sink("file", o);
    ASSERT_TRUE(s);
    ASSERT_TRUE((*s)->open());
    for (int k = 0; k < run; ++k) ASSERT_TRUE((*s)->publish(test::golden_result(), nullptr));
    (*s)->close();
  }
  bool nl = false;
  EXPECT_EQ(lines_of(dir + "/r.jsonl", &nl).size(), 4u);
  EXPECT_EQ(lines_of(dir + "/r.1.jsonl", &nl).size(), 3u);
  EXPECT_EQ(lines_of(dir + "/r.2.jsonl", &nl).size(), 2u);
  EXPECT_FALSE(fs::exists(dir + "/r.3.jsonl"));
}
