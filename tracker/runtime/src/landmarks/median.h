#pragma once
// Per-column median of n rows (run_median of the float and the fixed-point runtime), without
// allocation: insertion sort of at most 64 values per column.
#include <algorithm>
#include <array>
#include <cstddef>

namespace facet::tracker {

// rows: n rows of `cols` values; emit(c, lo, hi) receives the middle value(s) of column c (lo == hi
// when n is odd).
template <typename T, typename Emit>
void column_medians(const T* rows, int n, size_t cols, Emit&& emit) {
  std::array<T, 64> v{};
  n = std::clamp(n, 1, 64);
  for (size_t c = 0; c < cols; ++c) {
    for (int r = 0; r < n; ++r) {
      const T x = rows[size_t(r) * cols + c];
      int j = r;
      while (j > 0 && v[size_t(j - 1)] > x) v[size_t(j)] = v[size_t(j - 1)], --j;
      v[size_t(j)] = x;
    }
    emit(c, v[size_t((n - 1) / 2)], v[size_t(n / 2)]);
  }
}

}  // namespace facet::tracker
