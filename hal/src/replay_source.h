#pragma once
// Private: the replay camera's sources (replay_camera.cpp). The .y4m source is built into hal; the
// video-file and image-folder sources decode through OpenCV's videoio and imgcodecs, which bring
// ~200 shared libraries (FFmpeg, GStreamer, GDAL...), so they live in the loadable module
// facet_hal_media (media/replay_media.cpp, facet/hal/module.h), loaded when such a source is
// first opened.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "facet/hal/error.h"

namespace facet::hal {

// A source yields decoded images one at a time; rewind() restarts it (loop=1).
class Source {
 public:
  virtual ~Source() = default;
  // Fills `bgr` (colour sources) or `grey` (y4m); false at end of stream, Error on bad data.
  // EBADMSG: this frame cannot be decoded; the next read moves on past it (or ends).
  virtual Result<bool> read(cv::Mat& image) = 0;
  virtual Result<void> rewind() = 0;
  virtual double fps() const = 0;  // the source's own rate; 0 when it has none
  virtual int64_t count() const = 0;
  virtual int width() const = 0;
  virtual int height() const = 0;
  virtual bool colour() const = 0;
};

// The module's entry points; `version` changes whenever this table or Source does.
struct ReplayMediaApi {
  int version;
  // A video file (OpenCV VideoCapture, FFmpeg backend). May throw cv::Exception on a damaged file.
  Result<std::unique_ptr<Source>> (*open_video)(const std::string& path);
  // A folder of .jpg/.jpeg/.png/.pgm/.ppm/.bmp images, sorted by name. May throw as above.
  Result<std::unique_ptr<Source>> (*open_folder)(const std::string& dir);
};
constexpr int kReplayMediaApiVersion = 1;

}  // namespace facet::hal

// Exported by the module (C linkage: a plain dlsym name).
extern "C" const facet::hal::ReplayMediaApi* facet_hal_media_api();
