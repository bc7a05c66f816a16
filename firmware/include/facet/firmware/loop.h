#pragma once
// Loop: facetd's real-time pipeline (DESIGN §1 "The loop"):
//
//   capture thread ──latest frame wins──► tracker thread ──► per-sink bounded queue ──► sink thread
//
// - The capture thread reads the camera. If the tracker has not taken the previous frame yet, that
//   frame is replaced (a stale drop, counted). Sequence gaps (frames the camera itself lost) are
//   counted. ETIMEDOUT is a stall (counted, waited again); ENODATA ends a finite source (orderly end:
//   the last frame is tracked, every queue drains, the run returns kEndOfStream); EBADMSG is an
//   undecodable frame (counted, skipped; max_bad_frames in a row end the run with an error, and so
//   does the end of a finite source that had any); any other error is a camera loss: the camera is
//   closed once the pipeline has let go of its frames, then reopened with bounded exponential
//   backoff (ReopenPolicy), and the tracker is reset. A reopened camera that fails before its first
//   frame counts as a failed reopen attempt.
// - No exception leaves a thread: one thrown by the tracker or a sink costs that item (counted as a
//   track or publish error); one thrown elsewhere ends the run with an error naming the thread.
// - The tracker thread tracks the newest frame, applies the user controls, and pushes the result
//   (with its frame) to every sink's queue; a full queue drops its OLDEST entry (counted per sink).
// - Each sink runs on its own thread; a slow sink only fills its own queue.
// - A sink that cannot start (open() fails: a port in use, an unreachable address) does not stop
//   the run: it is logged, its thread retries open() with bounded exponential backoff
//   (LoopOptions::sink_retry) while the tracker and the other sinks run, and the results that reach
//   it meanwhile are dropped and counted (SinkStats::down_drops). SinkStats says how often it
//   failed to start, the first and the last error, and whether it is running now.
// Latency histograms: capture → tracked, tracker time, capture → published and tracked → published
// (over all sinks), and the loop overhead per publish (capture → published minus the tracker time).
//
// Ownership: the Loop owns the tracker, the sinks and the camera it opens. run() blocks; stop(),
// request_recenter() and stats() may be called from any other thread while it runs.
// Real time: no heap allocation per frame in the loop itself (queues are preallocated rings);
// optional SCHED_FIFO and CPU pinning per thread (a warning when the system refuses them).

#include <array>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "facet/firmware/config.h"
#include "facet/firmware/controls.h"
#include "facet/firmware/stats.h"
#include "facet/hal/camera.h"
#include "facet/output/sink.h"
#include "facet/tracker/tracker.h"

namespace facet::firmware {

struct LoopOptions {
  std::string camera_uri;
  int timeout_ms = 200;
  ReopenPolicy reopen;
  RealtimeConfig realtime;
  ControlsConfig controls;
  int64_t max_frames = -1;  // stop after this many tracked frames (benchmarks, tests); -1 = no limit
  int max_bad_frames = 30;  // undecodable frames in a row that end the run with an error
  // A sink whose open() failed is retried after initial_ms, doubling up to max_ms (max_attempts is
  // not used: a sink is retried until the run ends).
  ReopenPolicy sink_retry{500, 10000, 0};
};

struct SinkSlot {
  std::unique_ptr<output::Sink> sink;
  int queue_depth = 2;
};

enum class LoopState { kStarting, kRunning, kCameraLost, kStopping, kEnded };
std::string_view to_string(LoopState s);

enum class LoopEnd { kStopped, kEndOfStream, kMaxFrames };
std::string_view to_string(LoopEnd e);

struct SinkStats {
  std::string name;
  uint64_t queue_drops = 0;   // oldest entries dropped because the queue was full
  uint64_t publish_errors = 0;
  // Start-up: open() failures (each attempt), whether the sink is running now, the results it lost
  // while down, and the first and latest open() errors ("" when it never failed).
  uint64_t start_failures = 0;
  bool running = false;
  uint64_t down_drops = 0;
  std::string first_start_error, last_start_error;
  output::SinkCounters counters;  // the sink's own
  LatencyHistogram::Summary capture_to_published;
};

struct LoopStats {
  LoopState state = LoopState::kStarting;
  uint64_t frames_captured = 0;
  uint64_t frames_tracked = 0;
  uint64_t stale_drops = 0;        // frames replaced before the tracker took them
  uint64_t sequence_gaps = 0;      // frames missing from the camera's sequence numbers
  uint64_t timeouts = 0;           // camera waits that timed out (stalls)
  uint64_t camera_losses = 0;
  uint64_t reopen_attempts = 0;
  uint64_t reopens = 0;            // successful reopens
  uint64_t tracker_resets = 0;
  uint64_t track_errors = 0;
  uint64_t bad_frames = 0;         // frames the camera could not decode (EBADMSG), skipped
  uint64_t acquisitions = 0;       // transitions into tracking
  uint64_t redetections = 0;       // acquisitions after the first (the face was lost and found again)
  uint64_t losses = 0;             // transitions out of tracking
  uint64_t sink_drops = 0;         // sum of queue drops and the sinks' own drops
  uint64_t heartbeat = 0;          // advances while the tracker thread is alive (watchdog)
  LatencyHistogram::Summary capture_to_tracked, tracker_time, capture_to_published, tracked_to_published,
      loop_overhead;
  std::vector<SinkStats> sinks;
  // The latest result, for the status line.
  tracker::TrackState track_state = tracker::TrackState::kSearching;
  int faces_seen = 0;
  float last_tracker_ms = 0;
  std::array<int, 3> top_shapes{-1, -1, -1};
  std::array<float, 3> top_weights{};
};

class Loop {
 public:
  using CameraOpener = std::function<Result<std::unique_ptr<hal::Camera>>(const std::string& uri)>;

  Loop(LoopOptions options, std::unique_ptr<tracker::Tracker> tracker, std::vector<SinkSlot> sinks,
       CameraOpener opener = nullptr);
  ~Loop();
  Loop(const Loop&) = delete;
  Loop& operator=(const Loop&) = delete;

  // Opens the camera and the sinks, runs until stop(), the end of a finite source, or max_frames.
  // A sink that fails to open is retried (see above), not an error of the run.
  // Errors: the first camera open failing, reopen giving up
  // (ReopenPolicy.max_attempts), undecodable frames (see above) or a thread's exception, each
  // naming the camera, sink or thread.
  Result<LoopEnd> run();
  void stop();
  // The user's recenter control: every sink's recenter() runs on its own thread before its next
  // publish, and the sink takes its next tracked result as the neutral pose (output/pose.h).
  void request_recenter();
  LoopStats stats() const;

 private:
  struct Item {
    tracker::TrackResult result;
    hal::FramePtr frame;
    int64_t tracker_ns = 0;
  };
  struct SinkRunner;

  void capture_main();
  void capture_loop();
  // The capture thread's steps. kGo: carry on with this iteration; kNext: the next one; kEnd: stop.
  struct Capture;
  enum class Step { kGo, kNext, kEnd };
  Step reopen_camera(Capture& c);                    // after a loss: back-off, then one open attempt
  Step capture_failed(Capture& c, const Error& e);   // next() failed: timeout, bad data, end, loss
  void deliver(Capture& c, const hal::FramePtr& f);  // a frame: counters, then the mailbox
  bool give_up(const Capture& c, const Error& e);    // reopen.max_attempts exhausted: fails the run
  void tracker_main();
  void tracker_loop();
  // The tracker thread's steps: the next frame from the mailbox (kNone: woke without one), the
  // acquisition/loss counters, the status line's fields.
  enum class Mail { kFrame, kNone, kEnd };
  Mail wait_for_frame(hal::FramePtr& frame);
  void count_transition(tracker::TrackState prev, tracker::TrackState state);
  void record_status(const tracker::TrackResult& r, int64_t tracker_ns);
  void sink_main(SinkRunner& s);
  void sink_loop(SinkRunner& s);
  void fail_run(Error e);  // records the run's first fatal error and stops
  bool wait_stop_for(int ms);
  bool try_open(SinkRunner& s);  // one open() attempt; logs and records the outcome
  bool pipeline_idle();
  Result<void> open_camera_now();
  void finish(LoopEnd end);

  LoopOptions options_;
  std::unique_ptr<tracker::Tracker> tracker_;
  std::vector<std::unique_ptr<SinkRunner>> sinks_;
  CameraOpener opener_;
  Controls controls_;
  std::unique_ptr<hal::Camera> camera_;

  // Stop / end.
  mutable std::mutex stop_mu_;
  std::condition_variable stop_cv_;
  std::atomic<bool> stop_{false};
  LoopEnd end_ = LoopEnd::kStopped;
  std::optional<Error> fatal_;

  // Capture → tracker mailbox (latest frame wins).
  std::mutex mail_mu_;
  std::condition_variable mail_cv_;
  hal::FramePtr mail_;
  bool capture_done_ = false;
  std::atomic<bool> tracker_busy_{false};
  std::atomic<bool> reset_tracker_{false};

  // Counters (written by one thread each, read by stats()).
  std::atomic<int> state_{int(LoopState::kStarting)};
  std::atomic<uint64_t> frames_captured_{0}, frames_tracked_{0}, stale_drops_{0}, sequence_gaps_{0}, timeouts_{0},
      camera_losses_{0}, reopen_attempts_{0}, reopens_{0}, tracker_resets_{0}, track_errors_{0}, acquisitions_{0},
      redetections_{0}, losses_{0}, heartbeat_{0}, bad_frames_{0};
  LatencyHistogram capture_to_tracked_, tracker_time_, capture_to_published_, tracked_to_published_, overhead_;

  mutable std::mutex status_mu_;
  tracker::TrackState last_state_ = tracker::TrackState::kSearching;
  int last_faces_ = 0;
  float last_tracker_ms_ = 0;
  std::array<int, 3> top_shapes_{-1, -1, -1};
  std::array<float, 3> top_weights_{};
};

}  // namespace facet::firmware
