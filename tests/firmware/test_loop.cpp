// The loop on the replay camera with faults injected (drops, stalls, black frames, a vanishing
// camera): counters and recovery asserted. Timing-free: the sleeps in the fixtures only create the
// conditions (a slow tracker, a slow sink); no assertion is about elapsed time.

#include <gtest/gtest.h>

#include <future>

#include "facet/firmware/loop.h"
#include "loop_fixtures.h"
#include "test_data.h"

namespace facet::firmware {
namespace {

using namespace std::chrono_literals;

// Polls `pred` until it holds or `limit` passes; false on timeout, so that a test stops its loop
// and fails instead of waiting forever.
template <class Pred>
bool eventually(Pred pred, std::chrono::milliseconds limit = 20s) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > end) return false;
    std::this_thread::sleep_for(2ms);
  }
  return true;
}

struct Rig {
  test::FakeTracker::Shared tracker;
  test::RecordingSink::Shared fast, slow;
  std::string clip;

  explicit Rig(int frames = 40) { clip = test::write_clip(test::scratch_dir("loop"), frames); }

  std::unique_ptr<Loop> make(const std::string& query, std::chrono::milliseconds tracker_cost = 0ms,
                             std::chrono::milliseconds slow_cost = 0ms, int slow_depth = 2,
                             LoopOptions o = LoopOptions()) {
    o.camera_uri = "replay:" + clip + (query.empty() ? "" : "?" + query);
    if (o.reopen.initial_ms == 100) o.reopen = {5, 20, 0};
    o.timeout_ms = o.timeout_ms == 200 ? 50 : o.timeout_ms;
    o.controls.smoothing.enabled = false;
    std::vector<SinkSlot> sinks;
    sinks.push_back({std::make_unique<test::RecordingSink>("fast", &fast, 0ms), 64});
    sinks.push_back({std::make_unique<test::RecordingSink>("slow", &slow, slow_cost), slow_depth});
    return std::make_unique<Loop>(o, std::make_unique<test::FakeTracker>(&tracker, tracker_cost), std::move(sinks));
  }
};

bool strictly_increasing(const std::vector<uint64_t>& v) {
  for (size_t i = 1; i < v.size(); ++i) {
    if (v[i] <= v[i - 1]) return false;
  }
  return true;
}

TEST(Loop, EndOfFiniteSourceIsAnOrderlyEnd) {
  Rig rig;
  auto loop = rig.make("pace=fast");
  auto r = loop->run();
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(*r, LoopEnd::kEndOfStream);
  auto st = loop->stats();
  EXPECT_EQ(st.state, LoopState::kEnded);
  EXPECT_EQ(st.frames_captured, 40u);
  EXPECT_EQ(st.frames_tracked + st.stale_drops, 40u);
  EXPECT_EQ(st.sequence_gaps, 0u);
  EXPECT_EQ(st.camera_losses, 0u);
  // The last frame was tracked and reached every sink before the end (the queues drained).
  ASSERT_FALSE(rig.fast.seqs.empty());
  EXPECT_EQ(rig.fast.seqs.back(), 39u);
  EXPECT_EQ(rig.slow.seqs.back(), 39u);
  EXPECT_EQ(rig.fast.seqs.size(), st.frames_tracked);
  EXPECT_TRUE(strictly_increasing(rig.fast.seqs));
  EXPECT_TRUE(rig.fast.frames_present);
  EXPECT_TRUE(rig.fast.opened && rig.fast.closed && rig.slow.closed);
  EXPECT_EQ(st.capture_to_published.count, st.sinks[0].counters.published + st.sinks[1].counters.published);
  EXPECT_EQ(st.capture_to_tracked.count, st.frames_tracked);
}

TEST(Loop, CameraDropsAreCountedAsSequenceGaps) {
  Rig rig;
  auto loop = rig.make("pace=fast&drop=4");
  ASSERT_TRUE(loop->run());
  auto st = loop->stats();
  EXPECT_EQ(st.frames_captured, 30u);  // seq 3, 7, ..., 39 dropped by the camera
  EXPECT_EQ(st.sequence_gaps, 9u);     // the drop of seq 39 is after the last frame: not a visible gap
}

TEST(Loop, StallIsWaitedOutWithTimeoutsCounted) {
  Rig rig;
  LoopOptions o;
  o.timeout_ms = 50;
  auto loop = rig.make("pace=fast&stall_ms=300&stall_at=5", 0ms, 0ms, 2, o);
  auto r = loop->run();
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, LoopEnd::kEndOfStream);
  auto st = loop->stats();
  EXPECT_EQ(st.timeouts, 5u);  // 300 ms of stall in 50 ms waits: five timeouts, then the frame
  EXPECT_EQ(st.frames_captured, 40u);
  EXPECT_EQ(st.camera_losses, 0u);
}

TEST(Loop, BlackFramesLoseTheFaceAndItIsRedetected) {
  Rig rig;
  auto loop = rig.make("fps=300&black_at=10&black_count=5");  // paced: the tracker sees most frames
  ASSERT_TRUE(loop->run());
  auto st = loop->stats();
  // Which frames the tracker saw depends on scheduling (a loaded machine drops some as stale, even
  // all of 0-9), so the expected counts follow from the frames it did see: a face before the black
  // frames, a black one, and a face after.
  bool face_before = false, black = false, face_after = false;
  for (auto s : rig.tracker.seqs) {
    face_before = face_before || s < 10;
    black = black || (s >= 10 && s < 15);
    face_after = face_after || s >= 15;
  }
  ASSERT_TRUE(face_after);  // the last frame is always tracked
  const bool lost = face_before && black;
  EXPECT_EQ(st.losses, lost ? 1u : 0u);
  EXPECT_EQ(st.redetections, lost ? 1u : 0u);
  EXPECT_EQ(st.acquisitions, (face_before ? 1u : 0u) + (lost || !face_before ? 1u : 0u));
}

TEST(Loop, SlowTrackerTakesTheNewestFrameAndCountsStaleOnes) {
  Rig rig;
  auto loop = rig.make("fps=200", 20ms);  // frames every 5 ms, tracking takes 20 ms
  ASSERT_TRUE(loop->run());
  auto st = loop->stats();
  EXPECT_EQ(st.frames_captured, 40u);
  EXPECT_GT(st.stale_drops, 0u);
  EXPECT_EQ(st.frames_tracked + st.stale_drops, st.frames_captured);
  EXPECT_TRUE(strictly_increasing(rig.tracker.seqs));
  EXPECT_EQ(rig.tracker.seqs.back(), 39u);
}

TEST(Loop, SlowSinkDropsItsOldestEntriesAndNeverSlowsTheOthers) {
  Rig rig;
  auto loop = rig.make("fps=500", 0ms, 15ms, 2);
  ASSERT_TRUE(loop->run());
  auto st = loop->stats();
  ASSERT_EQ(st.sinks.size(), 2u);
  EXPECT_EQ(st.sinks[0].queue_drops, 0u);
  EXPECT_EQ(rig.fast.seqs.size(), st.frames_tracked);  // the fast sink saw everything
  EXPECT_GT(st.sinks[1].queue_drops, 0u);
  EXPECT_EQ(rig.slow.seqs.size() + st.sinks[1].queue_drops, st.frames_tracked);
  EXPECT_EQ(st.sink_drops, st.sinks[1].queue_drops);
  // Drop-oldest: what is published stays in order and the newest result is the last one published.
  EXPECT_TRUE(strictly_increasing(rig.slow.seqs));
  EXPECT_EQ(rig.slow.seqs.back(), rig.fast.seqs.back());
}

TEST(Loop, VanishingCameraIsReopenedAndTheTrackerReset) {
  Rig rig;
  LoopOptions o;
  o.max_frames = 35;
  auto loop = rig.make("pace=fast&vanish_after=10", 0ms, 0ms, 2, o);
  auto r = loop->run();
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(*r, LoopEnd::kMaxFrames);
  auto st = loop->stats();
  EXPECT_GE(st.camera_losses, 3u);
  EXPECT_GE(st.reopens, 3u);
  EXPECT_EQ(st.reopen_attempts, st.reopens);  // each reopen worked at the first try
  EXPECT_LE(st.reopens, st.camera_losses);
  EXPECT_EQ(st.sequence_gaps, 0u);  // a reopened camera's numbering restarts: not a gap
  EXPECT_GE(st.tracker_resets, 1u);
  EXPECT_EQ(uint64_t(rig.tracker.resets), st.tracker_resets);
  EXPECT_EQ(st.frames_tracked, 35u);
}

TEST(Loop, ReopenGivesUpAfterMaxAttempts) {
  Rig rig;
  LoopOptions o;
  o.camera_uri = "replay:" + rig.clip + "?pace=fast&vanish_after=3";
  o.reopen = {1, 4, 3};
  int opens = 0;
  auto opener = [&](const std::string& uri) -> Result<std::unique_ptr<hal::Camera>> {
    if (opens++ == 0) return hal::open_camera(uri);
    return fail(ENODEV, "test: /dev/video9 is gone");
  };
  std::vector<SinkSlot> sinks;
  sinks.push_back({std::make_unique<test::RecordingSink>("fast", &rig.fast, 0ms), 4});
  Loop loop(o, std::make_unique<test::FakeTracker>(&rig.tracker, 0ms), std::move(sinks), opener);
  auto r = loop.run();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ENODEV);
  EXPECT_NE(r.error().message.find("3 attempts"), std::string::npos) << r.error().message;
  auto st = loop.stats();
  EXPECT_EQ(st.reopen_attempts, 3u);
  EXPECT_EQ(st.camera_losses, 1u);
  EXPECT_EQ(st.frames_captured, 3u);
  EXPECT_TRUE(rig.fast.closed);
}

TEST(Loop, StopEndsAnEndlessSourcePromptly) {
  Rig rig;
  auto loop = rig.make("loop=1&fps=100");
  auto fut = std::async(std::launch::async, [&] { return loop->run(); });
  const bool tracked = eventually([&] { return loop->stats().frames_tracked >= 5; });
  loop->stop();
  EXPECT_TRUE(tracked) << "the loop tracked " << loop->stats().frames_tracked << " frames in 20 s";
  // Generous bound that only catches a hang.
  ASSERT_EQ(fut.wait_for(20s), std::future_status::ready);
  auto r = fut.get();
  ASSERT_TRUE(r);
  EXPECT_EQ(*r, LoopEnd::kStopped);
  EXPECT_TRUE(rig.fast.closed);
}

// A sink whose open() fails until `allowed` is set (a port held by another program), then works.
class FlakyOpenSink final : public output::Sink {
 public:
  explicit FlakyOpenSink(std::atomic<bool>* allowed) : allowed_(allowed) {}
  std::string_view name() const override { return "flaky"; }
  Result<void> open() override {
    ++attempts;
    if (!allowed_->load()) return fail(EADDRINUSE, "cannot bind 127.0.0.1:49983: Address already in use");
    return {};
  }
  Result<void> publish(const tracker::TrackResult&, const hal::FramePtr&) override {
    ++counters_.published;
    published.store(counters_.published);
    return {};
  }
  void close() override { closed = true; }
  output::SinkCounters counters() const override { return counters_; }
  std::atomic<int> attempts{0};
  std::atomic<uint64_t> published{0};
  std::atomic<bool> closed{false};

 private:
  std::atomic<bool>* allowed_;
  output::SinkCounters counters_;
};

TEST(Loop, ASinkThatCannotStartIsRetriedAndNeverStopsTheOthers) {
  Rig rig;
  std::atomic<bool> allowed{false};
  LoopOptions o;
  o.camera_uri = "replay:" + rig.clip + "?loop=1&fps=100";
  o.timeout_ms = 50;
  o.sink_retry = {5, 40, 0};
  o.controls.smoothing.enabled = false;
  std::vector<SinkSlot> sinks;
  auto flaky = std::make_unique<FlakyOpenSink>(&allowed);
  FlakyOpenSink* f = flaky.get();
  sinks.push_back({std::move(flaky), 2});
  sinks.push_back({std::make_unique<test::RecordingSink>("fast", &rig.fast, 0ms), 64});
  Loop loop(o, std::make_unique<test::FakeTracker>(&rig.tracker, 0ms), std::move(sinks));
  auto fut = std::async(std::launch::async, [&] { return loop.run(); });
  // The other sink publishes and the failing one is retried while it stays down.
  EXPECT_TRUE(eventually([&] {
    std::lock_guard<std::mutex> lock(rig.fast.mu);
    return rig.fast.seqs.size() >= 20 && f->attempts.load() >= 3;
  }));
  LoopStats down = loop.stats();
  EXPECT_FALSE(down.sinks[0].running);
  EXPECT_GE(down.sinks[0].start_failures, 2u);
  EXPECT_GT(down.sinks[0].down_drops, 0u);
  EXPECT_NE(down.sinks[0].first_start_error.find("EADDRINUSE"), std::string::npos) << down.sinks[0].first_start_error;
  EXPECT_TRUE(down.sinks[1].running);
  EXPECT_EQ(down.sinks[1].start_failures, 0u);
  EXPECT_EQ(down.sinks[0].counters.published, 0u);
  // The port frees: a retry starts the sink and it publishes.
  allowed.store(true);
  EXPECT_TRUE(eventually([&] { return f->published.load() >= 5; }));
  loop.stop();
  ASSERT_EQ(fut.wait_for(20s), std::future_status::ready);
  auto r = fut.get();
  ASSERT_TRUE(r) << r.error().message;  // not an error of the run
  LoopStats st = loop.stats();
  EXPECT_TRUE(st.sinks[0].running);
  EXPECT_EQ(st.sinks[0].start_failures, uint64_t(f->attempts.load() - 1));
  EXPECT_GE(st.sinks[0].counters.published, 5u);
  EXPECT_TRUE(f->closed.load());
  EXPECT_GE(st.sink_drops, st.sinks[0].down_drops);
}

TEST(Loop, FirstCameraOpenFailureIsAnErrorNamingIt) {
  Rig rig;
  LoopOptions o;
  o.camera_uri = "replay:/nonexistent/clip.y4m";
  Loop loop(o, std::make_unique<test::FakeTracker>(&rig.tracker, 0ms), {});
  auto r = loop.run();
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("/nonexistent/clip.y4m"), std::string::npos);
}

TEST(Loop, RealtimeRequestsThatAreRefusedOnlyWarn) {
  Rig rig(10);
  LoopOptions o;
  o.realtime.sched_fifo = true;
  o.realtime.priority = 5;
  o.realtime.capture_cpu = 0;
  o.realtime.tracker_cpu = 0;
  o.realtime.sink_cpu = 1023;  // no such CPU: refused, a warning
  auto loop = rig.make("pace=fast", 0ms, 0ms, 2, o);
  auto r = loop->run();
  ASSERT_TRUE(r) << r.error().message;
  EXPECT_EQ(loop->stats().frames_captured, 10u);
  // What was granted is applied to the tracking thread: pinned to CPU 0 (always there), and
  // SCHED_FIFO at the configured priority where this process may have it.
  std::lock_guard<std::mutex> lock(rig.tracker.mu);
  cpu_set_t all;
  ASSERT_EQ(sched_getaffinity(0, sizeof all, &all), 0);
  if (CPU_COUNT(&all) > 1) {
    EXPECT_EQ(CPU_COUNT(&rig.tracker.affinity), 1);
    EXPECT_TRUE(CPU_ISSET(0, &rig.tracker.affinity));
  }
  sched_param probe{};
  probe.sched_priority = 5;
  const bool fifo_allowed = [&] {
    bool ok = false;
    std::thread([&] { ok = pthread_setschedparam(pthread_self(), SCHED_FIFO, &probe) == 0; }).join();
    return ok;
  }();
  if (fifo_allowed) {
    EXPECT_EQ(rig.tracker.policy, SCHED_FIFO);
    EXPECT_EQ(rig.tracker.priority, 5);
  } else {
    EXPECT_EQ(rig.tracker.policy, SCHED_OTHER);  // refused: a warning, and the loop runs
  }
}

TEST(Loop, RecenterReachesEverySinkBeforeItsNextPublish) {
  Rig rig;
  LoopOptions o;
  o.controls.recenter = RecenterMode::kFirstTracked;
  auto loop = rig.make("pace=fast", 0ms, 0ms, 2, o);
  ASSERT_TRUE(loop->run());
  ASSERT_EQ(rig.fast.recenters.size(), 1u);
  EXPECT_EQ(rig.fast.recenters[0], 0u);  // before the first result
  ASSERT_EQ(rig.slow.recenters.size(), 1u);
  // At run time: requested from another thread, delivered once per sink.
  Rig rig2;
  auto loop2 = rig2.make("loop=1&fps=200");
  auto fut = std::async(std::launch::async, [&] { return loop2->run(); });
  // Requested once the sink has published (not only once the tracker has tracked: under load the
  // sink's thread may not have run yet, and the request would then come before its first publish).
  auto published = [&] {
    std::lock_guard<std::mutex> lock(rig2.fast.mu);
    return rig2.fast.seqs.size();
  };
  if (!eventually([&] { return published() >= 3; })) {
    loop2->stop();
    FAIL() << "the fast sink published " << published() << " results in 20 s";
  }
  loop2->request_recenter();
  for (int i = 0; i < 5000; ++i) {  // bounded: a lost request fails below instead of hanging
    {
      std::lock_guard<std::mutex> lock(rig2.fast.mu);
      if (!rig2.fast.recenters.empty()) break;
    }
    std::this_thread::sleep_for(2ms);
  }
  loop2->stop();
  ASSERT_EQ(fut.wait_for(20s), std::future_status::ready);
  EXPECT_EQ(rig2.fast.recenters.size(), 1u);
  EXPECT_GE(rig2.fast.recenters[0], 1u);
}

TEST(Backoff, DoublesUpToTheBoundAndResets) {
  Backoff b(100, 1000);
  std::vector<int> got;
  for (int i = 0; i < 6; ++i) got.push_back(b.next_ms());
  EXPECT_EQ(got, (std::vector<int>{100, 200, 400, 800, 1000, 1000}));
  EXPECT_EQ(b.attempts(), 6);
  b.reset();
  EXPECT_EQ(b.next_ms(), 100);
  Backoff big(1000, 600000);
  for (int i = 0; i < 100; ++i) EXPECT_LE(big.next_ms(), 600000);  // no overflow after many attempts
}

TEST(LatencyHistogram, QuantilesWithinResolution) {
  LatencyHistogram h;
  for (int i = 1; i <= 1000; ++i) h.record(int64_t(i) * 10000);  // 10 µs .. 10 ms
  auto s = h.summary();
  EXPECT_EQ(s.count, 1000u);
  EXPECT_NEAR(s.p50_ms, 5.0, 5.0 * 0.04);
  EXPECT_NEAR(s.p99_ms, 9.9, 9.9 * 0.04);
  EXPECT_DOUBLE_EQ(s.max_ms, 10.0);
  EXPECT_NEAR(s.mean_ms, 5.005, 0.01);
  LatencyHistogram empty;
  EXPECT_EQ(empty.summary().count, 0u);
}

}  // namespace
}  // namespace facet::firmware
