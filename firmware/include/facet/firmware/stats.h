#pragma once
// Measurement helpers of the loop: a latency histogram and the camera-reopen backoff.
//
// LatencyHistogram represents the distribution of one latency (e.g. capture → published) with
// ~3 % resolution from 1 µs to ~38 hours, in fixed memory: record() never allocates, so it can run
// per frame on a real-time thread. Thread safety: record() and summary() may be called concurrently
// from any threads (relaxed atomics; a summary taken during records is approximate by those records).

#include <array>
#include <atomic>
#include <cstdint>

namespace facet::firmware {

class LatencyHistogram {
 public:
  struct Summary {
    uint64_t count = 0;
    double p50_ms = 0, p99_ms = 0, max_ms = 0, mean_ms = 0;
  };

  void record(int64_t ns);
  Summary summary() const;
  // The value at quantile q in [0, 1], milliseconds (bucket midpoint; exact max for q = 1).
  double quantile_ms(double q) const;

 private:
  static constexpr int kSub = 32;                 // sub-buckets per power of two
  static constexpr int kBuckets = kSub * 34;      // up to 2^38 µs
  static int index_of(uint64_t us);
  static double midpoint_us(int index);

  std::array<std::atomic<uint64_t>, kBuckets> counts_{};
  std::atomic<uint64_t> count_{0};
  std::atomic<uint64_t> sum_us_{0};
  std::atomic<int64_t> max_ns_{0};
};

// Backoff: the bounded exponential wait between camera reopen attempts (no restart storm):
// initial, 2×initial, 4×initial, … capped at max. Not thread-safe (the capture thread owns it).
class Backoff {
 public:
  Backoff(int initial_ms, int max_ms) : initial_ms_(initial_ms), max_ms_(max_ms) {}
  // The wait before the next attempt, and counts the attempt.
  int next_ms();
  // After a success: the next loss starts again from initial.
  void reset() { attempts_ = 0; }
  int attempts() const { return attempts_; }

 private:
  int initial_ms_, max_ms_;
  int attempts_ = 0;
};

}  // namespace facet::firmware
