#pragma once
// Private: the YUV4MPEG2 reader behind the replay camera (also the .y4m fuzz target's entry).
// A stream is "YUV4MPEG2 W<w> H<h> [F<n>:<d>] [C<chroma>] ...\n" then per frame "FRAME[ params]\n"
// and the planes (luma, then chroma for 4:2:0; only luma for mono).
//
// Bounds: the header and each FRAME line are at most kY4mMaxLine bytes; W and H are decimal
// integers in [1, kY4mMaxSide] with W × H ≤ kY4mMaxPixels; the stream must hold at least one
// frame (so a header cannot make the reader allocate more than the file holds). Every violation
// is an Error naming the stream, never an exception.
// Thread safety: a Y4mReader is used by one thread.

#include <cstdint>
#include <istream>
#include <string>

#include "facet/hal/error.h"

namespace facet::hal {

inline constexpr size_t kY4mMaxLine = 1024;
inline constexpr int kY4mMaxSide = 8192;
inline constexpr int64_t kY4mMaxPixels = int64_t(8192) * 4320;

struct Y4mHeader {
  int width = 0;
  int height = 0;
  double fps = 0;  // from F<n>:<d>; 0 when absent or not a positive ratio
  size_t luma_bytes = 0;
  size_t chroma_bytes = 0;  // 0 for mono
};

class Y4mReader {
 public:
  // Reads the header from `in` (positioned at its start). `name` is used in messages; `stream_bytes`
  // is the stream's total size. EBADMSG for a malformed header, EINVAL for a size out of bounds or
  // larger than the stream, ENOTSUP for a chroma other than mono or 4:2:0.
  static Result<Y4mReader> open(std::istream& in, std::string name, uint64_t stream_bytes);

  const Y4mHeader& header() const { return header_; }
  // Reads the next frame's luma into `luma` (header().luma_bytes bytes) and skips its chroma.
  // false at a clean end of stream; EBADMSG for a truncated frame or a missing FRAME tag, after
  // which the stream is treated as ended (later calls return false: framing is lost).
  Result<bool> read_frame(std::istream& in, uint8_t* luma);
  int64_t frames_read() const { return frame_; }
  // Back to the first frame (`data_start` is where the header ended).
  std::streampos data_start() const { return data_start_; }
  void rewound() {
    frame_ = 0;
    broken_ = false;
  }

 private:
  std::string name_;
  Y4mHeader header_;
  std::streampos data_start_;
  int64_t frame_ = 0;
  bool broken_ = false;
};

}  // namespace facet::hal
