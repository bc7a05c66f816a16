#pragma once
// VideoWriter: BGR frames into a video file through libavformat/libavcodec, with every write and
// the close checked: a full disk or a lost file is an Error naming the file, never a silently
// unplayable file.
//
// The container follows the extension and is chosen so that a writer killed without close()
// (SIGKILL, a second signal, a power cut) still leaves a playable file:
//   .mp4 .m4v .mov  fragmented MP4 (empty moov first, one fragment per keyframe, a keyframe every
//                   second): everything up to the last complete fragment plays
//   .mkv            Matroska (clusters play without the index written at close)
//   .avi            MJPEG in AVI; its index is written at close (a killed file plays in players
//                   that scan, e.g. ffmpeg, not in all)
// Codecs: MPEG-4 Part 2 (mp4, mkv), MJPEG (avi). Each packet is flushed to the file as written,
// so data reaches the kernel at once and write errors surface on the frame that caused them.
// An odd width or height is rounded up to even (4:2:0); frames are scaled to the opened size.
// Ownership: the writer owns its file and codec state. Thread safety: one thread per writer.
// The encoder lives in the loadable module facet_output_media (facet/hal/module.h), loaded at
// the first open() of a supported path: without it open() is ENOENT naming the module.

#include <cstdint>
#include <memory>
#include <string>

#include "facet/hal/error.h"

namespace facet::output {

class VideoWriter {
 public:
  VideoWriter();
  ~VideoWriter();  // closes without reporting; call close() to see errors
  VideoWriter(const VideoWriter&) = delete;
  VideoWriter& operator=(const VideoWriter&) = delete;

  // True when `path` has an extension listed above.
  static bool supported(const std::string& path);
  // Creates `path` for frames of width × height (each 1–16384) at `fps` (> 0). EINVAL for an
  // unsupported extension or size; errno codes (ENOENT, EACCES, ENOSPC, ...) naming the file.
  Result<void> open(const std::string& path, int width, int height, double fps);
  // Encodes one frame: `bgr` holds height rows of width × 3 bytes, `stride` bytes apart.
  Result<void> write(const uint8_t* bgr, int width, int height, int stride);
  // Drains the encoder, writes the trailer and closes the file; the first error wins. Idempotent.
  Result<void> close();
  bool is_open() const;
  int64_t frames() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes a BGR image (height rows of width × 3 bytes, `stride` apart) as a PNG file (through the
// same module; OpenCV's imwrite, so the format follows the extension: name it .png). EIO naming
// the file; ENOENT naming the module when it is absent.
Result<void> write_png(const std::string& path, const uint8_t* bgr, int width, int height, int stride);

}  // namespace facet::output
