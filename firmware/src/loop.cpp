#include "facet/firmware/loop.h"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <cstring>

#include "facet/firmware/log.h"
#include "facet/hal/clock.h"

namespace facet::firmware {

namespace {

// Applies SCHED_FIFO and/or CPU pinning to the calling thread; refusals are warnings.
void apply_realtime(const char* thread, bool fifo, int priority, int cpu) {
  pthread_setname_np(pthread_self(), thread);
  if (fifo) {
    sched_param sp{};
    sp.sched_priority = priority;
    int e = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (e != 0) {
      FACET_LOG_WARN("%s thread: SCHED_FIFO priority %d refused (%s: %s); running SCHED_OTHER", thread, priority,
                     errno_name(e).c_str(), std::strerror(e));
    } else {
      FACET_LOG_DEBUG("%s thread: SCHED_FIFO priority %d", thread, priority);
    }
  }
  if (cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    int e = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
    if (e != 0) {
      FACET_LOG_WARN("%s thread: pinning to CPU %d refused (%s: %s); not pinned", thread, cpu,
                     errno_name(e).c_str(), std::strerror(e));
    } else {
      FACET_LOG_DEBUG("%s thread: pinned to CPU %d", thread, cpu);
    }
  }
}

}  // namespace

std::string_view to_string(LoopState s) {
  switch (s) {
    case LoopState::kStarting: return "starting";
    case LoopState::kRunning: return "running";
    case LoopState::kCameraLost: return "camera-lost";
    case LoopState::kStopping: return "stopping";
    case LoopState::kEnded: return "ended";
  }
  return "?";
}

std::string_view to_string(LoopEnd e) {
  switch (e) {
    case LoopEnd::kStopped: return "stopped";
    case LoopEnd::kEndOfStream: return "end_of_stream";
    case LoopEnd::kMaxFrames: return "max_frames";
  }
  return "?";
}

// One sink, its bounded drop-oldest ring and its thread.
struct Loop::SinkRunner {
  std::unique_ptr<output::Sink> sink;
  std::string name;
  std::vector<Item> ring;  // preallocated, capacity = queue depth
  size_t head = 0, size = 0;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;  // the tracker has finished: drain and exit
  std::atomic<bool> busy{false};
  std::atomic<bool> recenter{false};
  std::atomic<uint64_t> queue_drops{0}, publish_errors{0};
  // Start state (written by run() before the thread starts, then by the sink's thread; read by
  // stats() under mu).
  bool open = false;
  uint64_t start_failures = 0, down_drops = 0;
  std::string first_start_error, last_start_error;
  std::chrono::steady_clock::time_point next_retry{};
  std::unique_ptr<Backoff> retry;
  LatencyHistogram capture_to_published;
  output::SinkCounters counters;  // copied after each publish, under mu
  std::thread thread;

  // The ring, under mu. push: at capacity the oldest entry goes, counted in queue_drops.
  void push(const Item& item) {
    if (size == ring.size()) {
      drop_oldest();
      queue_drops.fetch_add(1, std::memory_order_relaxed);
    }
    Item& slot = ring[(head + size) % ring.size()];
    slot.result = item.result;
    slot.frame = item.frame;
    slot.tracker_ns = item.tracker_ns;
    ++size;
  }
  void drop_oldest() {
    ring[head].frame.reset();
    head = (head + 1) % ring.size();
    --size;
  }
  // The oldest entry into `out` (its frame moved, not copied); size > 0.
  void pop_oldest(Item& out) {
    Item& slot = ring[head];
    out.result = slot.result;
    out.frame = std::move(slot.frame);
    out.tracker_ns = slot.tracker_ns;
    head = (head + 1) % ring.size();
    --size;
  }
};

Loop::Loop(LoopOptions options, std::unique_ptr<tracker::Tracker> tracker, std::vector<SinkSlot> sinks,
           CameraOpener opener)
    : options_(std::move(options)),
      tracker_(std::move(tracker)),
      opener_(std::move(opener)),
      controls_(options_.controls) {
  if (!opener_) opener_ = [](const std::string& uri) { return hal::open_camera(uri); };
  for (auto& s : sinks) {
    auto r = std::make_unique<SinkRunner>();
    r->name = std::string(s.sink->name());
    r->sink = std::move(s.sink);
    r->ring.resize(size_t(std::max(1, s.queue_depth)));
    r->recenter = options_.controls.recenter == RecenterMode::kFirstTracked;
    r->retry = std::make_unique<Backoff>(options_.sink_retry.initial_ms, options_.sink_retry.max_ms);
    sinks_.push_back(std::move(r));
  }
}

Loop::~Loop() { stop(); }

void Loop::request_recenter() {
  for (auto& s : sinks_) s->recenter.store(true);
}

void Loop::stop() {
  {
    std::lock_guard<std::mutex> lock(stop_mu_);
    stop_.store(true);
  }
  stop_cv_.notify_all();
  mail_cv_.notify_all();
}

bool Loop::wait_stop_for(int ms) {
  std::unique_lock<std::mutex> lock(stop_mu_);
  return stop_cv_.wait_for(lock, std::chrono::milliseconds(ms), [&] { return stop_.load(); });
}

void Loop::finish(LoopEnd end) {
  {
    std::lock_guard<std::mutex> lock(stop_mu_);
    if (!stop_.load()) end_ = end;
  }
  stop();
}

Result<void> Loop::open_camera_now() {
  auto cam = opener_(options_.camera_uri);
  if (!cam) return unexpected<Error>(cam.error());
  if (auto r = (*cam)->start(); !r) return fail(r.error().code, "camera '" + options_.camera_uri + "': " + r.error().message);
  camera_ = std::move(*cam);
  return {};
}

bool Loop::pipeline_idle() {
  {
    std::lock_guard<std::mutex> lock(mail_mu_);
    if (mail_ || tracker_busy_.load()) return false;
  }
  for (auto& s : sinks_) {
    std::lock_guard<std::mutex> lock(s->mu);
    if (s->size > 0 || s->busy.load()) return false;
  }
  return true;
}

Result<LoopEnd> Loop::run() {
  if (auto r = open_camera_now(); !r) return unexpected<Error>(r.error());
  FACET_LOG_INFO("camera %s: %s", options_.camera_uri.c_str(), camera_->info().description.c_str());
  for (auto& s : sinks_) {
    s->sink->set_source(camera_->info());
    (void)try_open(*s);  // a sink that cannot start is retried by its own thread
  }
  state_.store(int(LoopState::kRunning));
  for (auto& s : sinks_) s->thread = std::thread([this, &s] { sink_main(*s); });
  std::thread tracker([this] { tracker_main(); });
  std::thread capture([this] { capture_main(); });

  capture.join();
  {
    std::lock_guard<std::mutex> lock(mail_mu_);
    capture_done_ = true;
  }
  mail_cv_.notify_all();
  tracker.join();
  for (auto& s : sinks_) {
    {
      std::lock_guard<std::mutex> lock(s->mu);
      s->done = true;
    }
    s->cv.notify_all();
  }
  for (auto& s : sinks_) {
    s->thread.join();
    std::lock_guard<std::mutex> lock(s->mu);
    if (s->open) s->sink->close();
    s->counters = s->sink->counters();
  }
  if (camera_) {
    camera_->stop();
    camera_.reset();
  }
  state_.store(int(LoopState::kEnded));
  if (fatal_) return unexpected<Error>(*fatal_);
  return end_;
}

void Loop::capture_main() {
  try {
    capture_loop();
  } catch (const std::exception& e) {
    // A module broke its no-throw contract (e.g. an allocation failure): end the run with an error.
    fail_run(Error(EFAULT, "camera '" + options_.camera_uri + "': capture thread: " + e.what()));
  }
}

void Loop::fail_run(Error e) {
  {
    std::lock_guard<std::mutex> lock(stop_mu_);
    if (!fatal_) fatal_ = std::move(e);
  }
  stop();
}

// The capture thread's state between frames.
struct Loop::Capture {
  explicit Capture(Backoff b) : backoff(b) {}
  Backoff backoff;
  bool have_seq = false;
  uint64_t last_seq = 0;
  // Reopens since the last frame: a camera that opens but never delivers counts as a failed one.
  int failed_reopens = 0;
  bool frame_since_open = true;
  int bad_in_a_row = 0;
  std::optional<Error> first_bad;
};

bool Loop::give_up(const Capture& c, const Error& e) {
  if (options_.reopen.max_attempts <= 0 || c.failed_reopens < options_.reopen.max_attempts) return false;
  fail_run(Error(e.code, "camera '" + options_.camera_uri + "' did not come back after " +
                             std::to_string(c.failed_reopens) + " attempts: " + e.message));
  return true;
}

Loop::Step Loop::reopen_camera(Capture& c) {
  // Lost: wait (bounded exponential), then try to reopen.
  int wait = c.backoff.next_ms();
  FACET_LOG_INFO("camera %s: reopen attempt %d in %d ms", options_.camera_uri.c_str(), c.backoff.attempts(), wait);
  if (wait_stop_for(wait)) return Step::kEnd;
  reopen_attempts_.fetch_add(1);
  auto r = open_camera_now();
  if (!r) {
    ++c.failed_reopens;
    FACET_LOG_WARN("camera reopen failed: %s", r.error().to_string().c_str());
    return give_up(c, r.error()) ? Step::kEnd : Step::kNext;
  }
  c.frame_since_open = false;
  reopens_.fetch_add(1);
  c.have_seq = false;  // a reopened camera numbers its frames anew
  reset_tracker_.store(true);
  state_.store(int(LoopState::kRunning));
  FACET_LOG_INFO("camera %s: back (%s)", options_.camera_uri.c_str(), camera_->info().description.c_str());
  return Step::kGo;
}

Loop::Step Loop::capture_failed(Capture& c, const Error& e) {
  if (e.code == ETIMEDOUT) {
    timeouts_.fetch_add(1);
    return Step::kNext;
  }
  if (e.code == EBADMSG) {
    // Damaged data, not a lost camera: skip the frame; a source that keeps failing ends the run.
    bad_frames_.fetch_add(1);
    if (!c.first_bad) {
      c.first_bad = e;
      FACET_LOG_WARN("camera %s: %s (further undecodable frames counted)", options_.camera_uri.c_str(),
                     e.message.c_str());
    }
    if (++c.bad_in_a_row < options_.max_bad_frames) return Step::kNext;
    fail_run(Error(EBADMSG, "camera '" + options_.camera_uri + "': " + std::to_string(c.bad_in_a_row) +
                                " frames in a row could not be decoded: " + e.message));
    return Step::kEnd;
  }
  if (e.code == ENODATA) {
    if (c.first_bad) {
      // A finite source that held damaged frames ends with an error, after everything else played.
      fail_run(Error(EBADMSG, "camera '" + options_.camera_uri + "': the source ended after " +
                                  std::to_string(bad_frames_.load()) +
                                  " undecodable frame(s); the first: " + c.first_bad->message));
      return Step::kEnd;
    }
    // Orderly end: the tracker still takes the last frame (capture_done_), the queues drain.
    FACET_LOG_INFO("camera %s: end of stream", options_.camera_uri.c_str());
    std::lock_guard<std::mutex> lock(stop_mu_);
    if (!stop_.load()) end_ = LoopEnd::kEndOfStream;
    return Step::kEnd;
  }
  camera_losses_.fetch_add(1);
  state_.store(int(LoopState::kCameraLost));
  FACET_LOG_WARN("camera lost: %s", e.to_string().c_str());
  if (!c.frame_since_open) {
    ++c.failed_reopens;
    if (give_up(c, e)) return Step::kEnd;
  }
  camera_->stop();
  {
    // Drop the frame not yet tracked; then wait until no queue holds this camera's frames, because
    // driver-owned buffers must not outlive their camera.
    std::lock_guard<std::mutex> lock(mail_mu_);
    mail_.reset();
  }
  bool stopped = false;
  while (!pipeline_idle() && !(stopped = wait_stop_for(2))) {
  }
  if (stopped) return Step::kEnd;  // run() destroys the camera after the queues are gone
  camera_.reset();
  return Step::kNext;
}

void Loop::deliver(Capture& c, const hal::FramePtr& frame) {
  if (!c.frame_since_open) {
    c.frame_since_open = true;
    c.failed_reopens = 0;
    c.backoff.reset();
  }
  c.bad_in_a_row = 0;
  frames_captured_.fetch_add(1, std::memory_order_relaxed);
  if (c.have_seq && frame->sequence > c.last_seq + 1) sequence_gaps_.fetch_add(frame->sequence - c.last_seq - 1);
  c.have_seq = true;
  c.last_seq = frame->sequence;
  {
    std::lock_guard<std::mutex> lock(mail_mu_);
    if (mail_) stale_drops_.fetch_add(1, std::memory_order_relaxed);
    mail_ = frame;
  }
  mail_cv_.notify_one();
}

void Loop::capture_loop() {
  const auto& rt = options_.realtime;
  apply_realtime("facet-capture", rt.sched_fifo, std::min(99, rt.priority + 1), rt.capture_cpu);
  Capture c(Backoff(options_.reopen.initial_ms, options_.reopen.max_ms));
  const auto timeout = std::chrono::milliseconds(options_.timeout_ms);
  while (!stop_.load()) {
    if (!camera_) {
      const Step s = reopen_camera(c);
      if (s == Step::kEnd) break;
      if (s == Step::kNext) continue;
    }
    auto f = camera_->next(timeout);
    if (!f) {
      if (capture_failed(c, f.error()) == Step::kEnd) break;
      continue;
    }
    deliver(c, *f);
  }
}

void Loop::tracker_main() {
  try {
    tracker_loop();
  } catch (const std::exception& e) {
    fail_run(Error(EFAULT, std::string("tracker thread: ") + e.what()));
  }
}

Loop::Mail Loop::wait_for_frame(hal::FramePtr& frame) {
  std::unique_lock<std::mutex> lock(mail_mu_);
  mail_cv_.wait_for(lock, std::chrono::milliseconds(100), [&] { return mail_ || capture_done_ || stop_.load(); });
  heartbeat_.fetch_add(1, std::memory_order_relaxed);
  // A stop abandons the pending frame; the end of a stream (capture done, no stop) drains it.
  if (stop_.load()) return Mail::kEnd;
  if (!mail_) return capture_done_ ? Mail::kEnd : Mail::kNone;
  frame = std::move(mail_);
  mail_.reset();
  tracker_busy_.store(true);
  return Mail::kFrame;
}

void Loop::count_transition(tracker::TrackState prev, tracker::TrackState state) {
  if (state == tracker::TrackState::kTracking && prev != tracker::TrackState::kTracking) {
    if (acquisitions_.fetch_add(1) > 0) redetections_.fetch_add(1);
  }
  if (prev == tracker::TrackState::kTracking && state != tracker::TrackState::kTracking) losses_.fetch_add(1);
}

void Loop::record_status(const tracker::TrackResult& r, int64_t tracker_ns) {
  // The three largest blendshapes, for the status line (ties: the lower index first).
  std::array<int, tracker::kNumBlendshapes> order;
  for (int i = 0; i < tracker::kNumBlendshapes; ++i) order[size_t(i)] = i;
  std::partial_sort(order.begin(), order.begin() + 3, order.end(), [&](int a, int b) {
    const float wa = r.blendshapes[size_t(a)], wb = r.blendshapes[size_t(b)];
    return wa > wb || (wa == wb && a < b);
  });
  std::lock_guard<std::mutex> lock(status_mu_);
  last_state_ = r.state;
  last_faces_ = r.faces_seen;
  last_tracker_ms_ = float(tracker_ns) / 1e6f;
  for (size_t k = 0; k < 3; ++k) {
    top_shapes_[k] = order[k];
    top_weights_[k] = r.blendshapes[size_t(order[k])];
  }
}

void Loop::tracker_loop() {
  const auto& rt = options_.realtime;
  apply_realtime("facet-tracker", rt.sched_fifo, rt.priority, rt.tracker_cpu);
  tracker::TrackState prev = tracker::TrackState::kSearching;
  for (;;) {
    hal::FramePtr frame;
    const Mail mail = wait_for_frame(frame);
    if (mail == Mail::kEnd) break;
    if (mail == Mail::kNone) continue;
    if (reset_tracker_.exchange(false)) {
      tracker_->reset();
      controls_.reset();
      tracker_resets_.fetch_add(1);
      prev = tracker::TrackState::kSearching;
    }
    const int64_t t0 = hal::monotonic_ns();
    auto r = [&]() -> Result<tracker::TrackResult> {
      try {
        return tracker_->track(*frame);
      } catch (const std::exception& e) {  // a broken no-throw contract costs this frame only
        return fail(EFAULT, std::string("tracker threw: ") + e.what());
      }
    }();
    const int64_t t1 = hal::monotonic_ns();
    if (!r) {
      if (track_errors_.fetch_add(1) == 0) FACET_LOG_WARN("tracker: %s", r.error().to_string().c_str());
      tracker_busy_.store(false);
      continue;
    }
    Item item;
    item.result = std::move(*r);
    item.result.seq = frame->sequence;
    item.result.capture_ns = frame->capture_ns;
    if (item.result.done_ns == 0) item.result.done_ns = t1;
    item.tracker_ns = t1 - t0;
    capture_to_tracked_.record(t1 - frame->capture_ns);
    tracker_time_.record(t1 - t0);
    count_transition(prev, item.result.state);
    prev = item.result.state;
    controls_.apply(item.result);
    record_status(item.result, t1 - t0);
    item.frame = std::move(frame);
    for (auto& s : sinks_) {
      {
        std::lock_guard<std::mutex> lock(s->mu);
        s->push(item);
      }
      s->cv.notify_one();
    }
    item.frame.reset();
    tracker_busy_.store(false);
    uint64_t n = frames_tracked_.fetch_add(1, std::memory_order_relaxed) + 1;
    if (options_.max_frames > 0 && int64_t(n) >= options_.max_frames) finish(LoopEnd::kMaxFrames);
  }
}

bool Loop::try_open(SinkRunner& s) {
  auto r = [&]() -> Result<void> {
    try {
      return s.sink->open();
    } catch (const std::exception& e) {
      return fail(EFAULT, std::string("open threw: ") + e.what());
    }
  }();
  std::lock_guard<std::mutex> lock(s.mu);
  if (r) {
    if (s.start_failures > 0)
      FACET_LOG_INFO("sink %s: started after %llu failed attempt(s)", s.name.c_str(),
                     (unsigned long long)s.start_failures);
    s.open = true;
    s.retry->reset();
    return true;
  }
  const std::string msg = r.error().to_string();
  const int wait = s.retry->next_ms();
  s.next_retry = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait);
  if (s.start_failures++ == 0) {
    s.first_start_error = msg;
    FACET_LOG_WARN("sink %s: cannot start: %s; retrying (first in %d ms, backing off to %d ms); the other sinks run",
                   s.name.c_str(), msg.c_str(), wait, options_.sink_retry.max_ms);
  } else if (msg != s.last_start_error) {
    FACET_LOG_WARN("sink %s: still cannot start: %s", s.name.c_str(), msg.c_str());
  }
  s.last_start_error = msg;
  return false;
}

void Loop::sink_main(SinkRunner& s) {
  try {
    sink_loop(s);
  } catch (const std::exception& e) {
    fail_run(Error(EFAULT, "sink '" + s.name + "': thread: " + e.what()));
  }
}

void Loop::sink_loop(SinkRunner& s) {
  const auto& rt = options_.realtime;
  apply_realtime("facet-sink", false, 0, rt.sink_cpu);
  Item item;
  for (;;) {
    bool down = false;
    {
      std::unique_lock<std::mutex> lock(s.mu);
      if (!s.open) {
        // Not started: wake for the retry time, an item (dropped below) or the end of the run.
        s.cv.wait_until(lock, s.next_retry, [&] { return s.size > 0 || s.done; });
        if (s.done && s.size == 0) break;
        if (std::chrono::steady_clock::now() >= s.next_retry) {
          lock.unlock();
          const bool started = try_open(s);
          lock.lock();
          if (!started && s.size == 0) continue;
        }
        down = !s.open;
        if (s.size == 0) continue;
      } else {
        s.cv.wait(lock, [&] { return s.size > 0 || s.done; });
      }
      if (s.size == 0) break;  // done and drained
      if (down) {  // the result cannot be published: drop it, counted
        s.drop_oldest();
        ++s.down_drops;
        continue;
      }
      s.pop_oldest(item);
      s.busy.store(true);
    }
    auto r = [&]() -> Result<void> {
      try {
        if (s.recenter.exchange(false)) s.sink->recenter();
        return s.sink->publish(item.result, item.frame);
      } catch (const std::exception& e) {  // a broken no-throw contract costs this item only
        return fail(EFAULT, std::string("publish threw: ") + e.what());
      }
    }();
    const int64_t now = hal::monotonic_ns();
    item.frame.reset();
    {
      // counters() is read here, between publishes: a sink sees one call at a time.
      std::lock_guard<std::mutex> lock(s.mu);
      s.counters = s.sink->counters();
    }
    s.busy.store(false);
    if (!r) {
      if (s.publish_errors.fetch_add(1) == 0) {
        FACET_LOG_WARN("sink %s: %s (further errors counted, not logged)", s.name.c_str(),
                       r.error().to_string().c_str());
      }
      continue;
    }
    const int64_t c2p = now - item.result.capture_ns;
    s.capture_to_published.record(c2p);
    capture_to_published_.record(c2p);
    tracked_to_published_.record(now - item.result.done_ns);
    overhead_.record(c2p - item.tracker_ns);
  }
}

LoopStats Loop::stats() const {
  LoopStats st;
  st.state = LoopState(state_.load());
  st.frames_captured = frames_captured_.load();
  st.frames_tracked = frames_tracked_.load();
  st.stale_drops = stale_drops_.load();
  st.sequence_gaps = sequence_gaps_.load();
  st.timeouts = timeouts_.load();
  st.camera_losses = camera_losses_.load();
  st.reopen_attempts = reopen_attempts_.load();
  st.reopens = reopens_.load();
  st.tracker_resets = tracker_resets_.load();
  st.track_errors = track_errors_.load();
  st.bad_frames = bad_frames_.load();
  st.acquisitions = acquisitions_.load();
  st.redetections = redetections_.load();
  st.losses = losses_.load();
  st.heartbeat = heartbeat_.load();
  st.capture_to_tracked = capture_to_tracked_.summary();
  st.tracker_time = tracker_time_.summary();
  st.capture_to_published = capture_to_published_.summary();
  st.tracked_to_published = tracked_to_published_.summary();
  st.loop_overhead = overhead_.summary();
  for (const auto& s : sinks_) {
    SinkStats ss;
    ss.name = s->name;
    ss.queue_drops = s->queue_drops.load();
    ss.publish_errors = s->publish_errors.load();
    {
      std::lock_guard<std::mutex> lock(s->mu);
      ss.counters = s->counters;
      ss.running = s->open;
      ss.start_failures = s->start_failures;
      ss.down_drops = s->down_drops;
      ss.first_start_error = s->first_start_error;
      ss.last_start_error = s->last_start_error;
    }
    ss.capture_to_published = s->capture_to_published.summary();
    st.sink_drops += ss.queue_drops + ss.counters.dropped + ss.down_drops;
    st.sinks.push_back(std::move(ss));
  }
  {
    std::lock_guard<std::mutex> lock(status_mu_);
    st.track_state = last_state_;
    st.faces_seen = last_faces_;
    st.last_tracker_ms = last_tracker_ms_;
    st.top_shapes = top_shapes_;
    st.top_weights = top_weights_;
  }
  return st;
}

}  // namespace facet::firmware
