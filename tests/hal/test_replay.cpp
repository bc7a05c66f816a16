// The replay camera: real clips and folders from ../shared/data, synthetic .y4m files made here,
// every fault-injection option, and the bad inputs that must give a clear Error.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "facet/hal/camera.h"
#include "test_data.h"

namespace facet::hal {
namespace {

using std::chrono::milliseconds;

// Writes a y4m file with `frames` frames; pixel (x, y) of frame i has luma (x + y + i) & 255.
std::string write_y4m(const std::string& dir, const std::string& name, int w, int h, int frames,
                      const std::string& chroma = "420jpeg", int fps_num = 25, bool truncate = false) {
  std::string path = dir + "/" + name;
  std::ofstream o(path, std::ios::binary);
  o << "YUV4MPEG2 W" << w << " H" << h << " F" << fps_num << ":1 Ip A1:1 C" << chroma << "\n";
  size_t chroma_bytes = chroma.rfind("mono", 0) == 0 ? 0 : 2 * size_t((w + 1) / 2) * size_t((h + 1) / 2);
  for (int i = 0; i < frames; ++i) {
    o << "FRAME\n";
    std::vector<char> y(size_t(w) * size_t(h));
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) y[size_t(r) * size_t(w) + size_t(c)] = char((c + r + i) & 255);
    bool last = i == frames - 1;
    o.write(y.data(), std::streamsize(truncate && last ? y.size() / 2 : y.size()));
    if (!(truncate && last)) o << std::string(chroma_bytes, char(128));
  }
  return path;
}

struct Drained {
  std::vector<uint64_t> seqs;
  std::vector<int64_t> stamps;
  int width = 0, height = 0;
  Error end;
};

Drained drain(Camera& cam, size_t max = SIZE_MAX) {
  Drained d;
  EXPECT_TRUE(cam.start());
  while (d.seqs.size() < max) {
    auto f = cam.next(milliseconds(5000));
    if (!f) {
      d.end = f.error();
      break;
    }
    d.seqs.push_back((*f)->sequence);
    d.stamps.push_back((*f)->capture_ns);
    d.width = (*f)->luma.width;
    d.height = (*f)->luma.height;
  }
  cam.stop();
  return d;
}

TEST(Replay, FranckVideoFast) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  auto cam = open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  ASSERT_TRUE(cam) << cam.error().to_string();
  EXPECT_EQ((*cam)->info().width, 360);
  EXPECT_EQ((*cam)->info().height, 288);
  EXPECT_NEAR((*cam)->info().fps, 24.0, 0.01);
  auto d = drain(**cam);
  EXPECT_EQ(d.end.code, ENODATA) << d.end.to_string();
  ASSERT_EQ(d.seqs.size(), 4800u);
  EXPECT_EQ(d.width, 360);
  EXPECT_EQ(d.height, 288);
  for (size_t i = 0; i < d.seqs.size(); ++i) ASSERT_EQ(d.seqs[i], i);
  for (size_t i = 1; i < d.stamps.size(); ++i) ASSERT_GE(d.stamps[i], d.stamps[i - 1]);
}

TEST(Replay, DevImageFolder) {
  FACET_REQUIRE_DATA("faces-300w/dev/images");
  auto cam = open_camera("replay:" + test::data_dir() + "/faces-300w/dev/images?pace=fast");
  ASSERT_TRUE(cam) << cam.error().to_string();
  EXPECT_EQ((*cam)->info().frame_count, 165);
  auto d = drain(**cam);
  EXPECT_EQ(d.end.code, ENODATA);
  EXPECT_EQ(d.seqs.size(), 165u);
  EXPECT_EQ(d.width, 256);
  EXPECT_EQ(d.height, 256);
}

TEST(Replay, Y4mLumaAndColourFrameBytes) {
  auto dir = test::scratch_dir("y4m");
  for (std::string chroma : {"420jpeg", "mono"}) {
    auto path = write_y4m(dir, "c" + chroma + ".y4m", 17, 9, 3, chroma);
    auto cam = open_camera("replay:" + path + "?pace=fast");
    ASSERT_TRUE(cam) << cam.error().to_string();
    ASSERT_TRUE((*cam)->start());
    for (int i = 0; i < 3; ++i) {
      auto f = (*cam)->next(milliseconds(1000));
      ASSERT_TRUE(f) << f.error().to_string();
      const Frame& fr = **f;
      ASSERT_EQ(fr.luma.width, 17);
      ASSERT_EQ(fr.luma.height, 9);
      EXPECT_EQ(fr.luma.at(0, 0), i);
      EXPECT_EQ(fr.luma.at(16, 8), 24 + i);
      EXPECT_EQ(fr.luma.at(5, 3), 8 + i);
    }
    EXPECT_EQ((*cam)->next(milliseconds(1000)).error().code, ENODATA);
  }
}

TEST(Replay, RealtimeIntervalOnTimestamps) {
  auto dir = test::scratch_dir("rt");
  auto path = write_y4m(dir, "rt.y4m", 8, 8, 6);
  auto cam = open_camera("replay:" + path + "?fps=200");
  ASSERT_TRUE(cam);
  auto d = drain(**cam);
  ASSERT_EQ(d.stamps.size(), 6u);
  for (size_t i = 1; i < d.stamps.size(); ++i) EXPECT_EQ(d.stamps[i] - d.stamps[i - 1], 5000000);
}

TEST(Replay, LoopRestartsSource) {
  auto dir = test::scratch_dir("loop");
  auto path = write_y4m(dir, "l.y4m", 4, 4, 3);
  auto cam = open_camera("replay:" + path + "?pace=fast&loop=1");
  ASSERT_TRUE(cam);
  EXPECT_EQ((*cam)->info().frame_count, -1);
  auto d = drain(**cam, 10);
  ASSERT_EQ(d.seqs.size(), 10u);
  EXPECT_EQ(d.seqs.back(), 9u);
}

TEST(ReplayFaults, DropMakesSequenceGaps) {
  auto dir = test::scratch_dir("drop");
  auto path = write_y4m(dir, "d.y4m", 4, 4, 10);
  auto cam = open_camera("replay:" + path + "?pace=fast&drop=3");
  ASSERT_TRUE(cam);
  auto d = drain(**cam);
  EXPECT_EQ(d.seqs, (std::vector<uint64_t>{0, 1, 3, 4, 6, 7, 9}));
}

TEST(ReplayFaults, StallShiftsTimestampsAndTimesOut) {
  auto dir = test::scratch_dir("stall");
  auto path = write_y4m(dir, "s.y4m", 4, 4, 4);
  auto cam = open_camera("replay:" + path + "?fps=100&stall_ms=300&stall_at=2");
  ASSERT_TRUE(cam);
  ASSERT_TRUE((*cam)->start());
  std::vector<int64_t> stamps;
  int timeouts = 0;
  while (stamps.size() < 4) {
    auto f = (*cam)->next(milliseconds(100));
    if (!f) {
      ASSERT_EQ(f.error().code, ETIMEDOUT) << f.error().to_string();
      ++timeouts;
      continue;
    }
    stamps.push_back((*f)->capture_ns);
  }
  EXPECT_GE(timeouts, 2);  // a 300 ms stall seen through 100 ms timeouts
  EXPECT_EQ(stamps[1] - stamps[0], 10000000);
  EXPECT_EQ(stamps[2] - stamps[1], 10000000 + 300000000);
  EXPECT_EQ(stamps[3] - stamps[2], 10000000);
}

TEST(ReplayFaults, BlackFrames) {
  auto dir = test::scratch_dir("black");
  auto path = write_y4m(dir, "b.y4m", 6, 6, 5);
  auto cam = open_camera("replay:" + path + "?pace=fast&black_at=1&black_count=2");
  ASSERT_TRUE(cam);
  ASSERT_TRUE((*cam)->start());
  std::vector<int> corner;
  for (int i = 0; i < 5; ++i) {
    auto f = (*cam)->next(milliseconds(1000));
    ASSERT_TRUE(f);
    corner.push_back((*f)->luma.at(5, 5));
  }
  EXPECT_EQ(corner, (std::vector<int>{10, 0, 0, 13, 14}));
}

TEST(ReplayFaults, VanishGivesEnodev) {
  auto dir = test::scratch_dir("vanish");
  auto path = write_y4m(dir, "v.y4m", 4, 4, 10);
  auto cam = open_camera("replay:" + path + "?pace=fast&vanish_after=4");
  ASSERT_TRUE(cam);
  auto d = drain(**cam);
  EXPECT_EQ(d.seqs.size(), 4u);
  EXPECT_EQ(d.end.code, ENODEV);
  EXPECT_NE(d.end.message.find("vanish"), std::string::npos);
}

TEST(ReplayErrors, BadInputsGiveClearErrors) {
  auto dir = test::scratch_dir("bad");
  {
    auto r = open_camera("replay:" + dir + "/missing.mp4");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ENOENT);
    EXPECT_NE(r.error().message.find("missing.mp4"), std::string::npos);
  }
  {
    std::ofstream(dir + "/garbage.mp4") << "this is not a video file at all, just text";
    auto r = open_camera("replay:" + dir + "/garbage.mp4");
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("garbage.mp4"), std::string::npos);
  }
  {
    std::filesystem::create_directories(dir + "/empty");
    auto r = open_camera("replay:" + dir + "/empty");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ENOENT);
  }
  {
    auto path = write_y4m(dir, "trunc.y4m", 8, 8, 3, "420jpeg", 25, /*truncate=*/true);
    auto cam = open_camera("replay:" + path + "?pace=fast");
    ASSERT_TRUE(cam);
    auto d = drain(**cam);
    EXPECT_EQ(d.seqs.size(), 2u);
    EXPECT_EQ(d.end.code, EBADMSG);
    EXPECT_NE(d.end.message.find("truncated"), std::string::npos);
  }
  {
    auto path = write_y4m(dir, "zero.y4m", 0, 0, 0);
    auto r = open_camera("replay:" + path);
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("zero-size"), std::string::npos);
  }
  {
    std::ofstream(dir + "/bad.y4m", std::ios::binary) << "YUV4MPEG2 W4 H4 C444\n";
    auto r = open_camera("replay:" + dir + "/bad.y4m");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, ENOTSUP);
  }
  {
    auto r = open_camera("webcam:/dev/video0");
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("unknown scheme 'webcam'"), std::string::npos);
  }
  {
    auto path = write_y4m(dir, "ok.y4m", 4, 4, 1);
    auto r = open_camera("replay:" + path + "?pace=slow");
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("pace"), std::string::npos);
    auto r2 = open_camera("replay:" + path + "?fsp=3");
    ASSERT_FALSE(r2);
    EXPECT_NE(r2.error().message.find("'fsp'"), std::string::npos);
  }
}

}  // namespace
}  // namespace facet::hal
