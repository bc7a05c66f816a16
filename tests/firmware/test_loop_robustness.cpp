// The loop against a faulty world: damaged sources end with an error instead of endless reopens,
// a camera that dies right after every reopen is given up on, and no exception leaves a thread.
// A generous wait catches a hang (the defect these guard against); no assertion is about time.

#include <gtest/gtest.h>

#include <fstream>
#include <future>
#include <new>
#include <set>
#include <stdexcept>

#include "facet/firmware/loop.h"
#include "facet/hal/clock.h"
#include "loop_fixtures.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

using namespace std::chrono_literals;

// A camera whose next() is the test's function.
class ScriptedCamera final : public hal::Camera {
 public:
  using Next = std::function<Result<hal::FramePtr>()>;
  explicit ScriptedCamera(Next next) : next_(std::move(next)) {
    info_.uri = "scripted:";
    info_.width = 8;
    info_.height = 8;
    info_.fps = 30;
  }
  Result<void> start() override { return {}; }
  Result<hal::FramePtr> next(std::chrono::milliseconds) override { return next_(); }
  void stop() override {}
  const hal::CameraInfo& info() const override { return info_; }

 private:
  Next next_;
  hal::CameraInfo info_;
};

hal::FramePtr grey_frame(uint64_t seq) {
  auto f = std::make_shared<hal::Frame>();
  auto storage = std::make_shared<hal::HeapStorage>(64);
  std::fill(storage->bytes.get(), storage->bytes.get() + 64, uint8_t(120));
  f->luma = {storage->bytes.get(), 8, 8, 8};
  f->sequence = seq;
  f->capture_ns = hal::monotonic_ns();
  f->storage = storage;
  return f;
}

// Runs the loop on another thread; a run still going after 30 s is stopped and reported as a hang.
Result<LoopEnd> run_or_hang(Loop& loop, bool& hung) {
  auto fut = std::async(std::launch::async, [&] { return loop.run(); });
  hung = fut.wait_for(30s) != std::future_status::ready;
  if (hung) loop.stop();
  return fut.get();
}

struct Rig {
  test::FakeTracker::Shared tracker;
  test::RecordingSink::Shared sink;
  std::unique_ptr<Loop> make(LoopOptions o, Loop::CameraOpener opener = nullptr,
                             std::unique_ptr<tracker::Tracker> trk = nullptr) {
    o.reopen = {1, 4, o.reopen.max_attempts};
    o.timeout_ms = 50;
    o.controls.smoothing.enabled = false;
    std::vector<SinkSlot> sinks;
    sinks.push_back({std::make_unique<test::RecordingSink>("rec", &sink, 0ms), 64});
    if (!trk) trk = std::make_unique<test::FakeTracker>(&tracker, 0ms);
    return std::make_unique<Loop>(o, std::move(trk), std::move(sinks), std::move(opener));
  }
};

// A mono 64×48 y4m of `frames` whole frames and then one cut inside its luma plane.
std::string write_cut_clip(int frames) {
  std::string path = test::write_clip(test::scratch_dir("cut"), frames);
  std::ofstream(path, std::ios::binary | std::ios::app) << "FRAME\n" << std::string(100, 'x');
  return path;
}

TEST(LoopRobustness, SourceCutMidStreamEndsWithAnErrorNotEndlessReopens) {
  for (const char* query : {"?pace=fast", "?pace=fast&loop=1"}) {
    SCOPED_TRACE(query);
    Rig rig;
    LoopOptions o;
    o.camera_uri = "replay:" + write_cut_clip(5) + query;
    auto loop = rig.make(o);
    bool hung = false;
    auto r = run_or_hang(*loop, hung);
    ASSERT_FALSE(hung) << "the loop replayed the damaged source until stopped";
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code, EBADMSG);
    EXPECT_NE(r.error().message.find("frame 5"), std::string::npos) << r.error().message;
    auto st = loop->stats();
    EXPECT_EQ(st.camera_losses, 0u);  // bad data is not a lost camera
    EXPECT_EQ(st.reopens, 0u);
    EXPECT_EQ(st.bad_frames, 1u);
    EXPECT_EQ(st.frames_captured, 5u);
    // Every sequence number reached the sink at most once.
    std::set<uint64_t> unique(rig.sink.seqs.begin(), rig.sink.seqs.end());
    EXPECT_EQ(unique.size(), rig.sink.seqs.size());
  }
}

TEST(LoopRobustness, LiveSourceThatKeepsSendingBadFramesEndsTheRun) {
  Rig rig;
  LoopOptions o;
  o.camera_uri = "scripted:";
  o.max_bad_frames = 5;
  int opens = 0;
  auto opener = [&](const std::string&) -> Result<std::unique_ptr<hal::Camera>> {
    ++opens;
    auto n = std::make_shared<uint64_t>(0);
    return std::unique_ptr<hal::Camera>(std::make_unique<ScriptedCamera>([n]() -> Result<hal::FramePtr> {
      // Two good frames, one bad, one good (isolated: skipped), then nothing but bad data.
      uint64_t i = (*n)++;
      if (i < 2 || i == 3) return grey_frame(i);
      return fail(EBADMSG, "scripted: corrupt MJPEG frame " + std::to_string(i));
    }));
  };
  auto loop = rig.make(o, opener);
  bool hung = false;
  auto r = run_or_hang(*loop, hung);
  ASSERT_FALSE(hung);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EBADMSG);
  EXPECT_NE(r.error().message.find("5 frames in a row"), std::string::npos) << r.error().message;
  EXPECT_EQ(opens, 1);
  auto st = loop->stats();
  EXPECT_EQ(st.bad_frames, 6u);  // the isolated one and the five in a row
  EXPECT_EQ(st.frames_captured, 3u);
  EXPECT_EQ(st.camera_losses, 0u);
}

TEST(LoopRobustness, CameraThatFailsRightAfterEveryReopenIsGivenUp) {
  Rig rig;
  LoopOptions o;
  o.camera_uri = "scripted:";
  o.reopen.max_attempts = 3;
  int opens = 0;
  auto opener = [&](const std::string&) -> Result<std::unique_ptr<hal::Camera>> {
    const bool first = opens++ == 0;
    auto n = std::make_shared<uint64_t>(0);
    return std::unique_ptr<hal::Camera>(std::make_unique<ScriptedCamera>([n, first]() -> Result<hal::FramePtr> {
      if (first && *n < 3) return grey_frame((*n)++);
      return fail(ENODEV, "scripted: /dev/video7 is gone");
    }));
  };
  auto loop = rig.make(o, opener);
  bool hung = false;
  auto r = run_or_hang(*loop, hung);
  ASSERT_FALSE(hung) << "opens: " << opens;
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ENODEV);
  EXPECT_NE(r.error().message.find("3 attempts"), std::string::npos) << r.error().message;
  EXPECT_EQ(opens, 4);  // the first camera and three reopens that never gave a frame
}

class ThrowingTracker final : public tracker::Tracker {
 public:
  Result<tracker::TrackResult> track(const hal::Frame&) override { throw std::runtime_error("resize of a 1-pixel image"); }
  void reset() override {}
};

class ThrowingSink final : public output::Sink {
 public:
  std::string_view name() const override { return "throwing"; }
  Result<void> open() override { return {}; }
  Result<void> publish(const tracker::TrackResult&, const hal::FramePtr&) override {
    throw std::length_error("vector too long");
  }
  void close() override {}
  output::SinkCounters counters() const override { return {}; }
};

TEST(LoopRobustness, ExceptionsFromTheTrackerCostOnlyTheirFrame) {
  Rig rig;
  LoopOptions o;
  o.camera_uri = "replay:" + test::write_clip(test::scratch_dir("throw"), 10) + "?pace=fast";
  auto loop = rig.make(o, nullptr, std::make_unique<ThrowingTracker>());
  bool hung = false;
  auto r = run_or_hang(*loop, hung);
  ASSERT_FALSE(hung);
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(*r, LoopEnd::kEndOfStream);
  auto st = loop->stats();
  EXPECT_GE(st.track_errors, 1u);
  EXPECT_EQ(st.track_errors + st.stale_drops, 10u);
  EXPECT_TRUE(rig.sink.seqs.empty());
}

TEST(LoopRobustness, ExceptionsFromASinkAreCountedPublishErrors) {
  test::FakeTracker::Shared shared;
  LoopOptions o;
  o.camera_uri = "replay:" + test::write_clip(test::scratch_dir("throw_sink"), 10) + "?pace=fast";
  o.controls.smoothing.enabled = false;
  std::vector<SinkSlot> sinks;
  sinks.push_back({std::make_unique<ThrowingSink>(), 64});
  Loop loop(o, std::make_unique<test::FakeTracker>(&shared, 0ms), std::move(sinks));
  bool hung = false;
  auto r = run_or_hang(loop, hung);
  ASSERT_FALSE(hung);
  ASSERT_TRUE(r) << r.error().message;
  auto st = loop.stats();
  ASSERT_EQ(st.sinks.size(), 1u);
  EXPECT_EQ(st.sinks[0].publish_errors, st.frames_tracked);
  EXPECT_GE(st.frames_tracked, 1u);
}

TEST(LoopRobustness, ExceptionFromTheCameraEndsTheRunWithAnError) {
  Rig rig;
  LoopOptions o;
  o.camera_uri = "scripted:";
  auto opener = [&](const std::string&) -> Result<std::unique_ptr<hal::Camera>> {
    return std::unique_ptr<hal::Camera>(
        std::make_unique<ScriptedCamera>([]() -> Result<hal::FramePtr> { throw std::bad_alloc(); }));
  };
  auto loop = rig.make(o, opener);
  bool hung = false;
  auto r = run_or_hang(*loop, hung);
  ASSERT_FALSE(hung);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("capture thread"), std::string::npos) << r.error().message;
  EXPECT_TRUE(rig.sink.closed);
}

}  // namespace
}  // namespace facet::firmware
