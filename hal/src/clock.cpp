#include "facet/hal/clock.h"

#include <cerrno>

namespace facet::hal {

void sleep_until_ns(int64_t deadline_ns) {
  timespec ts{};
  ts.tv_sec = time_t(deadline_ns / 1000000000);
  ts.tv_nsec = long(deadline_ns % 1000000000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace facet::hal
