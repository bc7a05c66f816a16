#pragma once
// Private: the interface between facet_video (video_writer.cpp, linked into facet_output) and the
// loadable module facet_output_media (av_video_encoder.cpp), which holds the code on FFmpeg's libav*
// and OpenCV's imgcodecs. The module is loaded (facet/hal/module.h) when a video or a PNG is first
// written, so a facetd that writes neither does not load those ~130 libraries.

#include <cstdint>
#include <cstring>
#include <memory>
#include <string>

#include "facet/hal/error.h"

namespace facet::output::media {

enum class VideoKind { kNone, kMp4, kMkv, kAvi };

// The container an output path asks for, by its extension (facet/output/video_writer.h).
inline VideoKind video_kind(const std::string& path) {
  auto ends_with = [&](const char* suffix) {
    const size_t n = std::strlen(suffix);
    return path.size() >= n && path.compare(path.size() - n, n, suffix) == 0;
  };
  if (ends_with(".mp4") || ends_with(".m4v") || ends_with(".mov")) return VideoKind::kMp4;
  if (ends_with(".mkv")) return VideoKind::kMkv;
  if (ends_with(".avi")) return VideoKind::kAvi;
  return VideoKind::kNone;
}

// VideoWriter's implementation; the same contract as facet/output/video_writer.h.
class VideoEncoder {
 public:
  virtual ~VideoEncoder() = default;
  virtual Result<void> open(const std::string& path, int width, int height, double fps) = 0;
  virtual Result<void> write(const uint8_t* bgr, int width, int height, int stride) = 0;
  virtual Result<void> close() = 0;
  virtual bool is_open() const = 0;
  virtual int64_t frames() const = 0;
};

// The module's entry points; `version` changes whenever this table or VideoEncoder does.
struct MediaApi {
  int version;
  std::unique_ptr<VideoEncoder> (*new_video_encoder)();
  // A BGR image (height rows of width × 3 bytes, `stride` apart) as a PNG file; EIO naming it.
  Result<void> (*write_png)(const std::string& path, const uint8_t* bgr, int width, int height, int stride);
};
constexpr int kMediaApiVersion = 1;

}  // namespace facet::output::media

// Exported by the module (C linkage: a plain dlsym name).
extern "C" const facet::output::media::MediaApi* facet_output_media_api();
