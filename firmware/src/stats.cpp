#include "facet/firmware/stats.h"

#include <algorithm>
#include <cmath>

namespace facet::firmware {

int LatencyHistogram::index_of(uint64_t us) {
  if (us < uint64_t(kSub)) return int(us);
  int e = 63 - __builtin_clzll(us);  // >= 5
  int idx = (e - 4) * kSub + int((us >> (e - 5)) & (kSub - 1));
  return std::min(idx, kBuckets - 1);
}

double LatencyHistogram::midpoint_us(int idx) {
  if (idx < kSub) return idx + 0.5;
  int e = idx / kSub + 4;
  int sub = idx % kSub;
  double width = std::ldexp(1.0, e - 5);
  return (kSub + sub) * width + width / 2;
}

void LatencyHistogram::record(int64_t ns) {
  if (ns < 0) ns = 0;
  uint64_t us = uint64_t(ns) / 1000;
  counts_[size_t(index_of(us))].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  sum_us_.fetch_add(us, std::memory_order_relaxed);
  int64_t prev = max_ns_.load(std::memory_order_relaxed);
  while (ns > prev && !max_ns_.compare_exchange_weak(prev, ns, std::memory_order_relaxed)) {
  }
}

double LatencyHistogram::quantile_ms(double q) const {
  uint64_t n = count_.load(std::memory_order_relaxed);
  if (n == 0) return 0;
  if (q >= 1.0) return double(max_ns_.load(std::memory_order_relaxed)) / 1e6;
  uint64_t rank = std::max<uint64_t>(1, uint64_t(std::ceil(q * double(n))));
  uint64_t seen = 0;
  for (int i = 0; i < kBuckets; ++i) {
    seen += counts_[size_t(i)].load(std::memory_order_relaxed);
    if (seen >= rank) {
      // Never report more than the true maximum (the top bucket's midpoint may exceed it).
      return std::min(midpoint_us(i) / 1e3, double(max_ns_.load(std::memory_order_relaxed)) / 1e6);
    }
  }
  return double(max_ns_.load(std::memory_order_relaxed)) / 1e6;
}

LatencyHistogram::Summary LatencyHistogram::summary() const {
  Summary s;
  s.count = count_.load(std::memory_order_relaxed);
  if (s.count == 0) return s;
  s.p50_ms = quantile_ms(0.50);
  s.p99_ms = quantile_ms(0.99);
  s.max_ms = double(max_ns_.load(std::memory_order_relaxed)) / 1e6;
  s.mean_ms = double(sum_us_.load(std::memory_order_relaxed)) / double(s.count) / 1e3;
  return s;
}

int Backoff::next_ms() {
  int shift = std::min(attempts_, 30);
  ++attempts_;
  int64_t d = int64_t(initial_ms_) << shift;
  return int(std::min<int64_t>(d, max_ms_));
}

}  // namespace facet::firmware
