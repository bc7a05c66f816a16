#pragma once
// Clocks. Capture times, latencies and pacing all use CLOCK_MONOTONIC nanoseconds (DESIGN §2).

#include <cstdint>
#include <ctime>

namespace facet::hal {

inline int64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

// Sleeps until the CLOCK_MONOTONIC time `deadline_ns` (returns at once if it has passed).
void sleep_until_ns(int64_t deadline_ns);

}  // namespace facet::hal
