// VideoWriter and write_png(): thin front ends that load the module facet_output_media (libav,
// imgcodecs; media_module.h) at the first video opened or PNG written.
#include "facet/output/video_writer.h"

#include "facet/hal/module.h"
#include "media_module.h"

namespace facet::output {

namespace {

// The module's table; `what` names the file that needs it.
Result<const media::MediaApi*> media_api(const std::string& what) {
  auto sym = hal::module_symbol("facet_output_media", "facet_output_media_api");
  if (!sym) return fail(sym.error().code, what + " needs facet's media module: " + sym.error().message);
  const media::MediaApi* api = reinterpret_cast<const media::MediaApi* (*)()>(*sym)();
  if (api == nullptr || api->version != media::kMediaApiVersion) {
    return fail(ENOEXEC, what + ": " + hal::module_dir() + "/" + hal::module_file("facet_output_media") +
                             " is of another facet build (interface version " +
                             std::to_string(api ? api->version : -1) + ", expected " +
                             std::to_string(media::kMediaApiVersion) + ")");
  }
  return api;
}

}  // namespace

struct VideoWriter::Impl {
  std::unique_ptr<media::VideoEncoder> encoder;  // made at the first open()
};

VideoWriter::VideoWriter() : impl_(std::make_unique<Impl>()) {}

VideoWriter::~VideoWriter() { (void)close(); }

bool VideoWriter::supported(const std::string& path) { return media::video_kind(path) != media::VideoKind::kNone; }

bool VideoWriter::is_open() const { return impl_->encoder && impl_->encoder->is_open(); }

int64_t VideoWriter::frames() const { return impl_->encoder ? impl_->encoder->frames() : 0; }

Result<void> VideoWriter::open(const std::string& path, int width, int height, double fps) {
  if (is_open()) return fail(EBUSY, "video '" + path + "': the writer is already open");
  if (!supported(path)) {
    return fail(EINVAL, "video '" + path + "': unsupported extension (use .mp4, .m4v, .mov, .mkv or .avi)");
  }
  if (!impl_->encoder) {
    auto api = media_api("video '" + path + "'");
    if (!api) return unexpected<Error>(api.error());
    impl_->encoder = (*api)->new_video_encoder();
  }
  return impl_->encoder->open(path, width, height, fps);
}

Result<void> VideoWriter::write(const uint8_t* bgr, int width, int height, int stride) {
  if (!impl_->encoder) return fail(EBADF, "video: write before open");
  return impl_->encoder->write(bgr, width, height, stride);
}

Result<void> VideoWriter::close() { return impl_->encoder ? impl_->encoder->close() : Result<void>{}; }

Result<void> write_png(const std::string& path, const uint8_t* bgr, int width, int height, int stride) {
  auto api = media_api("PNG '" + path + "'");
  if (!api) return unexpected<Error>(api.error());
  return (*api)->write_png(path, bgr, width, height, stride);
}

}  // namespace facet::output
