// The UVC function's pure parts: probe/commit negotiation against hand-written 34-byte blocks,
// sinks.uvc validation, the modes and their rates, the frame encoder (YUYV byte-exact, MJPEG
// decoded by OpenCV). The configfs tree is in test_gadget.cpp; the streaming over a real kernel
// is the emulated board's check (tests/output/usb/qemu/70-uvc.sh).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "facet/hal/camera.h"
#include "facet/output/usb/uvc.h"
#include "facet/output/usb/uvc_control.h"
#include "test_data.h"

using namespace facet;
using namespace facet::output::usb;
using nlohmann::json;

namespace {

std::vector<uint8_t> hex(const std::string& h) {
  std::vector<uint8_t> out;
  for (size_t i = 0; i < h.size();) {
    if (h[i] == ' ') {
      ++i;
      continue;
    }
    out.push_back(uint8_t(std::stoi(h.substr(i, 2), nullptr, 16)));
    i += 2;
  }
  return out;
}

std::string hex_of(const UvcReply& r) {
  if (r.stall()) return "stall";
  std::string s;
  char b[4];
  for (int i = 0; i < r.length; ++i) {
    std::snprintf(b, sizeof b, "%s%02x", i ? " " : "", r.data[size_t(i)]);
    s += b;
  }
  return s;
}

// YUYV 640×480 at 30 and 15 fps, YUYV 1280×720 at 10, MJPEG 1280×720 at 30 and 15; VS interface 1.
std::vector<UvcFormatDesc> test_formats() {
  return {{false, {{640, 480, {333333, 666667}, 614400}, {1280, 720, {1000000}, 1843200}}},
          {true, {{1280, 720, {333333, 666667}, 1843200}}}};
}

UvcNegotiator negotiator() {
  auto n = UvcNegotiator::make(test_formats(), 1, 3072);
  EXPECT_TRUE(n);
  return std::move(*n);
}

constexpr uint8_t kIn = 0xA1, kOut = 0x21;  // class, interface, device-to-host / host-to-device
UsbSetup req(uint8_t type, uint8_t request, uint8_t cs, uint16_t length, uint16_t index = 1) {
  return {type, request, uint16_t(cs << 8), index, length};
}

// Hand-encoded uvc_streaming_control blocks (LE): bmHint, format, frame, interval, 5 × u16 zero,
// dwMaxVideoFrameSize, dwMaxPayloadTransferSize 3072 (00 0c 00 00), dwClockFrequency 48 MHz
// (00 6c dc 02), bmFramingInfo 3, versions 1 1 1.
const std::string kDef =   // YUYV 640×480 @ 333333 (15 16 05 00), 614400 (00 60 09 00)
    "01 00 01 01 15 16 05 00 00 00 00 00 00 00 00 00 00 00 00 60 09 00 00 0c 00 00 00 6c dc 02 03 01 01 01";
const std::string kMax =   // MJPEG 1280×720 @ 333333, 1843200 (00 20 1c 00)
    "01 00 02 01 15 16 05 00 00 00 00 00 00 00 00 00 00 00 00 20 1c 00 00 0c 00 00 00 6c dc 02 03 01 01 01";
const std::string k720Yuyv =  // YUYV 1280×720 @ 1000000 (40 42 0f 00)
    "01 00 01 02 40 42 0f 00 00 00 00 00 00 00 00 00 00 00 00 20 1c 00 00 0c 00 00 00 6c dc 02 03 01 01 01";

}  // namespace

TEST(UvcControl, GetRequestsOnProbeAnswerGoldenBlocks) {
  UvcNegotiator n = negotiator();
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetDef, kVsProbeControl, 34))), kDef);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetMin, kVsProbeControl, 34))), kDef);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetMax, kVsProbeControl, 34))), kMax);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), kDef);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetInfo, kVsProbeControl, 1))), "03");
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetLen, kVsProbeControl, 2))), "22 00");
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetRes, kVsProbeControl, 34))), "stall");
  // A host asking for fewer bytes (UVC 1.0's 26) gets only those.
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 26))), kDef.substr(0, 26 * 3 - 1));
  EXPECT_EQ(n.stalls(), 1u);
}

TEST(UvcControl, CommitControlAnswersOnlyCurInfoLen) {
  UvcNegotiator n = negotiator();
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsCommitControl, 34))), kDef);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetInfo, kVsCommitControl, 1))), "03");
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetLen, kVsCommitControl, 2))), "22 00");
  for (uint8_t r : {kUvcGetMin, kUvcGetMax, kUvcGetDef, kUvcGetRes})
    EXPECT_EQ(hex_of(n.setup(req(kIn, r, kVsCommitControl, 34))), "stall") << int(r);
}

TEST(UvcControl, SetCurThenDataProbesAndCommits) {
  UvcNegotiator n = negotiator();
  // The host proposes YUYV 1280×720 at 30 fps: that frame has only 10 fps, so 10 it is.
  UvcReply r = n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34));
  ASSERT_FALSE(r.stall());
  EXPECT_EQ(r.length, 34);
  auto proposal = hex("01 00 01 02 15 16 05 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00 00");
  auto d = n.data(proposal);
  ASSERT_TRUE(d);
  EXPECT_FALSE(*d);  // a probe, not a commit
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), k720Yuyv);
  EXPECT_FALSE(n.has_commit());
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsCommitControl, 34)).stall());
  auto c = n.data(hex(k720Yuyv));
  ASSERT_TRUE(c);
  EXPECT_TRUE(*c);
  ASSERT_TRUE(n.has_commit());
  EXPECT_EQ(n.frame_of(n.committed()).width, 1280);
  EXPECT_FALSE(n.format_of(n.committed()).mjpeg);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsCommitControl, 34))), k720Yuyv);
  // A new enumeration forgets it.
  n.reset();
  EXPECT_FALSE(n.has_commit());
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsCommitControl, 34))), kDef);
}

TEST(UvcControl, OutOfRangeProposalIsClamped) {
  UvcNegotiator n = negotiator();
  // Format 7 (there are 2) → 2; frame 9 (MJPEG has 1) → 1; interval 0 → the default; the host's
  // frame size and payload size are replaced by the device's.
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34)).stall());
  ASSERT_TRUE(n.data(hex("01 00 07 09 00 00 00 00 00 00 00 00 00 00 00 00 00 00 ff ff ff ff ff ff ff ff 00 00 00 00 00 00 00 00")));
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), kMax);
  // Format 0 → 1, frame 0 → 1, interval 500000 (20 fps) → the nearest offered: 666667 (15 fps,
  // 2b 2c 0a 00) is 166667 away, 333333 is 166667 away too: the first listed (333333) wins a tie.
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34)).stall());
  ASSERT_TRUE(n.data(hex("00 00 00 00 20 a1 07 00")));
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), kDef);
  // 600000 → 666667 (15 fps).
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34)).stall());
  ASSERT_TRUE(n.data(hex("01 00 01 01 c0 27 09 00")));
  EXPECT_EQ(n.probe().dwFrameInterval, 666667u);
}

TEST(UvcControl, TruncatedDataIsRefusedOrCompletedNeverOverread) {
  UvcNegotiator n = negotiator();
  // 3 bytes: no frame index: nothing changes.
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34)).stall());
  auto d = n.data(hex("01 00 02"));
  ASSERT_FALSE(d);
  EXPECT_EQ(d.error().code, EBADMSG);
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), kDef);
  // 4 bytes: format 2 frame 1, the interval kept from the current probe (333333, offered by MJPEG).
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34)).stall());
  ASSERT_TRUE(n.data(hex("01 00 02 01")));
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), kMax);
  // A DATA event with no SET_CUR before it (or after a stalled one) is refused.
  EXPECT_FALSE(n.data(hex(kDef)));
  EXPECT_TRUE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 12)).stall());  // neither 26 nor 34 bytes
  EXPECT_FALSE(n.data(hex(kDef)));
  // Longer than 34 bytes: the rest is ignored.
  ASSERT_FALSE(n.setup(req(kOut, kUvcSetCur, kVsProbeControl, 34)).stall());
  std::vector<uint8_t> longer = hex(kDef);
  longer.resize(60, 0xee);
  ASSERT_TRUE(n.data(longer));
  EXPECT_EQ(hex_of(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34))), kDef);
}

TEST(UvcControl, OtherRequestsStall) {
  UvcNegotiator n = negotiator();
  EXPECT_TRUE(n.setup(req(kIn, kUvcGetCur, kVsProbeControl, 34, 0)).stall());  // the VideoControl interface
  EXPECT_TRUE(n.setup(req(kIn, kUvcGetCur, 0x03, 34)).stall());                // still-probe: not offered
  EXPECT_TRUE(n.setup(req(0x80, 0x06, kVsProbeControl, 34)).stall());          // a standard request
  EXPECT_TRUE(n.setup(req(0xC1, kUvcGetCur, kVsProbeControl, 34)).stall());    // vendor
  EXPECT_TRUE(n.setup(req(kIn, 0x99, kVsProbeControl, 34)).stall());           // no such request
  EXPECT_EQ(n.stalls(), 5u);
}

TEST(UvcControl, EncodeDecodeRoundTripsAndMakeRejectsEmpty) {
  StreamingControl c;
  c.bmHint = 0x0102;
  c.bFormatIndex = 3;
  c.bFrameIndex = 4;
  c.dwFrameInterval = 0x05060708;
  c.wCompQuality = 0x1234;
  c.dwMaxVideoFrameSize = 0xa0b0c0d0;
  c.bMaxVersion = 9;
  EXPECT_EQ(StreamingControl::decode(c.encode(), {}), c);
  EXPECT_FALSE(UvcNegotiator::make({}, 1, 3072));
  EXPECT_FALSE(UvcNegotiator::make({{false, {}}}, 1, 3072));
  EXPECT_FALSE(UvcNegotiator::make({{false, {{640, 480, {}, 614400}}}}, 1, 3072));
}

TEST(UvcOptions, DefaultsAndRangesNamed) {
  auto d = parse_uvc_options(json::object());
  ASSERT_TRUE(d);
  ASSERT_EQ(d->modes.size(), 2u);
  EXPECT_FALSE(d->modes[0].mjpeg);
  EXPECT_EQ(d->modes[0].width, 640);
  EXPECT_TRUE(d->modes[1].mjpeg);
  EXPECT_EQ(d->modes[1].height, 720);
  EXPECT_EQ(d->maxpacket, 3072);
  EXPECT_FALSE(d->overlay);
  struct Bad {
    json j;
    std::string says;
  } bad[] = {
      {{{"colour", true}}, "sinks.uvc.colour"},
      {{{"mjpeg_quality", 0}}, "sinks.uvc.mjpeg_quality: 0 is out of range [1, 100]"},
      {{{"maxpacket", 2000}}, "sinks.uvc.maxpacket: 2000 must be"},
      {{{"maxpacket", 4096}}, "sinks.uvc.maxpacket: 4096 is out of range"},
      {{{"interval", 17}}, "sinks.uvc.interval"},
      {{{"buffers", 1}}, "sinks.uvc.buffers"},
      {{{"overlay", "yes"}}, "sinks.uvc.overlay"},
      {{{"modes", json::array()}}, "sinks.uvc.modes: must be an array of 1..8"},
      {{{"modes", {{{"format", "h264"}}}}}, "sinks.uvc.modes[0].format"},
      {{{"modes", {{{"width", 641}}}}}, "sinks.uvc.modes[0].width: 641 must be even"},
      {{{"modes", {{{"width", 8}}}}}, "sinks.uvc.modes[0].width: 8 is out of range [16, 4096]"},
      {{{"modes", {{{"fps", {30, 0}}}}}}, "sinks.uvc.modes[0].fps[1]: 0 is out of range [1, 120]"},
      {{{"modes", {{{"fps", 29.97}}}}}, "sinks.uvc.modes[0].fps: expected an integer, got 29.97"},
      {{{"modes", {{{"fps", {30, "15"}}}}}}, "sinks.uvc.modes[0].fps[1]: expected an integer, got \"15\""},
      {{{"modes", {{{"size", 1}}}}}, "sinks.uvc.modes[0].size"},
      {json::array(), "sinks.uvc: options must be a JSON object"},
  };
  for (const auto& b : bad) {
    auto r = parse_uvc_options(b.j);
    ASSERT_FALSE(r) << b.j.dump();
    EXPECT_EQ(r.error().code, EINVAL);
    EXPECT_NE(r.error().message.find(b.says), std::string::npos) << r.error().message;
  }
  auto m = parse_uvc_options({{"modes", {{{"format", "mjpeg"}, {"width", 320}, {"height", 240}, {"fps", {15, 30, 15}}}}}});
  ASSERT_TRUE(m);
  EXPECT_EQ(m->modes[0].fps, (std::vector<int>{30, 15}));  // highest first, duplicates gone
}

TEST(UvcOptions, TheRegistryValidatesSinksUvc) {
  register_uvc_sink();
  EXPECT_TRUE(output::create_sink("uvc", {{"overlay", true}}));
  auto r = output::create_sink("uvc", {{"mjpeg_quality", 101}});
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("sinks.uvc.mjpeg_quality"), std::string::npos);
  // Without the USB gadget's streamer the sink refuses to open, saying why.
  auto s = output::create_sink("uvc", json::object());
  ASSERT_TRUE(s);
  auto o = (*s)->open();
  ASSERT_FALSE(o);
  EXPECT_NE(o.error().message.find("usb.enabled"), std::string::npos);
}

TEST(UvcModes, BandwidthAndCameraCapTheRates) {
  EXPECT_DOUBLE_EQ(uvc_iso_budget_bytes_per_s(3072, 1), 3060.0 * 8000);
  EXPECT_DOUBLE_EQ(uvc_iso_budget_bytes_per_s(1024, 1), 1012.0 * 8000);
  EXPECT_DOUBLE_EQ(uvc_iso_budget_bytes_per_s(1024, 4), 1012.0 * 1000);
  UvcOptions o = *parse_uvc_options({{"modes", {{{"width", 640}, {"height", 480}, {"fps", {30, 15}}},
                                                {{"width", 1280}, {"height", 720}, {"fps", {30, 15}}},
                                                {{"format", "mjpeg"}, {"width", 1280}, {"height", 720}, {"fps", {60, 30}}}}}});
  hal::CameraInfo cam;
  cam.width = 1920;
  cam.height = 1080;
  cam.fps = 30;
  cam.format = hal::PixelFormat::kMjpeg;
  auto s = uvc_function_spec(o, &cam);
  ASSERT_TRUE(s);
  ASSERT_EQ(s->formats.size(), 2u);
  const auto& yuyv = s->formats[0].frames;
  ASSERT_EQ(yuyv.size(), 2u);
  EXPECT_EQ(yuyv[0].intervals, (std::vector<uint32_t>{333333, 666667}));  // 614400 B × 30 fits 24.48 MB/s
  EXPECT_EQ(yuyv[1].intervals, (std::vector<uint32_t>{769231}));          // 1843200 B: neither 30 nor 15 fits: 13
  const auto& mjpeg = s->formats[1].frames;
  ASSERT_EQ(mjpeg.size(), 2u);                                            // 1280×720 and the camera's 1920×1080
  EXPECT_EQ(mjpeg[0].intervals, (std::vector<uint32_t>{333333}));         // 60 fps > the camera's 30
  EXPECT_EQ(mjpeg[1].width, 1920);
  EXPECT_EQ(mjpeg[1].intervals, (std::vector<uint32_t>{333333}));
  EXPECT_FALSE(s->notes.empty());
  // The defaults at maxpacket 1024: YUYV 640×480 only fits 13 fps.
  UvcOptions slow = *parse_uvc_options({{"maxpacket", 1024}});
  auto t = uvc_function_spec(slow, nullptr);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->formats[0].frames[0].intervals, (std::vector<uint32_t>{769231}));
}

namespace {

double psnr(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  d.convertTo(d, CV_64F);
  const double mse = cv::mean(d.mul(d))[0];
  return mse == 0 ? 99.0 : 10.0 * std::log10(255.0 * 255.0 / mse);
}

// A camera frame of `bytes` native bytes (a copy), as a V4L2 or replay camera hands it out.
hal::FramePtr native_frame(hal::PixelFormat fmt, int w, int h, std::span<const uint8_t> bytes) {
  auto st = std::make_shared<hal::HeapStorage>(bytes.size());
  std::memcpy(st->bytes.get(), bytes.data(), bytes.size());
  auto f = std::make_shared<hal::Frame>();
  f->native_format = fmt;
  f->native = {st->bytes.get(), st->size};
  f->native_width = w;
  f->native_height = h;
  f->storage = st;
  return f;
}

hal::FramePtr bgr_frame(const cv::Mat& img) {
  return native_frame(hal::PixelFormat::kBgr, img.cols, img.rows, {img.data, img.total() * 3});
}

cv::Mat replay_frame() {
  auto cam = hal::open_camera("replay:" + test::data_dir() + "/video/franck.mp4?pace=fast");
  EXPECT_TRUE(cam);
  if (!cam) return {};
  EXPECT_TRUE((*cam)->start());
  auto f = (*cam)->next(std::chrono::milliseconds(2000));
  EXPECT_TRUE(f);
  if (!f || (*f)->native_format != hal::PixelFormat::kBgr) return {};
  const hal::Frame& fr = **f;
  return cv::Mat(fr.native_height, fr.native_width, CV_8UC3, const_cast<uint8_t*>(fr.native.data())).clone();
}

}  // namespace

TEST(UvcEncoder, YuyvOfTheSameSizeIsTheFramesBytes) {
  // A YUYV camera buffer with padded rows (stride 1312 for 640 pixels).
  const int w = 640, h = 480, stride = 1312;
  std::vector<uint8_t> bytes(size_t(stride) * h);
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = uint8_t(i * 7 + (i >> 11));
  auto f = native_frame(hal::PixelFormat::kYuyv, w, h, bytes);
  auto* st = const_cast<uint8_t*>(f->native.data());
  UvcFrameEncoder enc;
  std::vector<uint8_t> out;
  ASSERT_TRUE(enc.encode(*f, {false, w, h, 85}, {}, out));
  ASSERT_EQ(out.size(), size_t(w) * h * 2);
  for (int y = 0; y < h; ++y)
    ASSERT_EQ(0, std::memcmp(out.data() + size_t(y) * w * 2, bytes.data() + size_t(y) * stride, size_t(w) * 2)) << y;
  // With the overlay on, the frame is re-encoded with two green dots: a flat grey frame stays
  // grey (Y 128, U 128, V 128 → Y 128 ± 1) except around (100,100) and (200,200).
  std::memset(st, 128, f->native.size());
  std::vector<float> lm = {100, 100, 200, 200};
  ASSERT_TRUE(enc.encode(*f, {false, w, h, 85}, lm, out));
  ASSERT_EQ(out.size(), size_t(w) * h * 2);
  size_t changed = 0;
  for (size_t i = 0; i < out.size(); i += 2) changed += std::abs(int(out[i]) - 128) > 2;
  EXPECT_GT(changed, 4u);    // the dots (radius 2 at 640 wide)
  EXPECT_LT(changed, 100u);  // and nothing else
  const size_t at = (size_t(100) * w + 100) * 2;
  EXPECT_EQ(int(out[at]), 144) << "the dot at (100,100) is green (BT.601 Y of 0,255,0), not grey";
}

TEST(UvcEncoder, ReplayFrameToYuyvAndMjpegDecodesBackClose) {
  FACET_REQUIRE_DATA("video/franck.mp4");
  cv::Mat src = replay_frame();
  ASSERT_FALSE(src.empty());
  auto f = bgr_frame(src);
  UvcFrameEncoder enc;
  std::vector<uint8_t> out;
  // YUYV at the replay's own size: decoded with OpenCV's YUYV → BGR.
  ASSERT_TRUE(enc.encode(*f, {false, src.cols & ~1, src.rows, 85}, {}, out));
  cv::Mat yuyv(src.rows, src.cols & ~1, CV_8UC2, out.data()), back;
  cv::cvtColor(yuyv, back, cv::COLOR_YUV2BGR_YUYV);
  const double p_yuyv = psnr(back, src(cv::Rect(0, 0, src.cols & ~1, src.rows)));
  EXPECT_GT(p_yuyv, 30.0);
  // MJPEG at 640×480 (a resize too): OpenCV's imdecode (its own libjpeg) against OpenCV's resize.
  ASSERT_TRUE(enc.encode(*f, {true, 640, 480, 85}, {}, out));
  ASSERT_GT(out.size(), 1000u);
  EXPECT_EQ(out[0], 0xFF);
  EXPECT_EQ(out[1], 0xD8);
  cv::Mat dec = cv::imdecode(out, cv::IMREAD_COLOR), ref;
  ASSERT_EQ(dec.cols, 640);
  ASSERT_EQ(dec.rows, 480);
  cv::resize(src, ref, cv::Size(640, 480), 0, 0, cv::INTER_AREA);
  const double p_jpeg = psnr(dec, ref);
  EXPECT_GT(p_jpeg, 30.0);
  std::printf("uvc encoder: %dx%d replay frame: YUYV PSNR %.1f dB; MJPEG q85 640x480 %zu bytes, PSNR %.1f dB\n",
              src.cols, src.rows, p_yuyv, out.size(), p_jpeg);
  std::vector<uint8_t> big;  // the size of an upscaled 720p frame, for docs/uvc.md's table
  ASSERT_TRUE(enc.encode(*f, {true, 1280, 720, 85}, {}, big));
  EXPECT_LT(big.size(), size_t(1280) * 720 * 2);  // within dwMaxVideoFrameBufferSize
  std::printf("uvc encoder: MJPEG q85 1280x720 (upscaled) %zu bytes\n", big.size());
  // A native JPEG of the requested size is passed through untouched.
  auto jf = native_frame(hal::PixelFormat::kMjpeg, 640, 480, out);
  std::vector<uint8_t> again;
  ASSERT_TRUE(enc.encode(*jf, {true, 640, 480, 85}, {}, again));
  EXPECT_EQ(again, out);
  // ... and decoded when it must change size.
  ASSERT_TRUE(enc.encode(*jf, {false, 320, 240, 85}, {}, again));
  EXPECT_EQ(again.size(), 320u * 240 * 2);
}

TEST(UvcEncoder, FrameWithoutPixelsIsAnError) {
  UvcFrameEncoder enc;
  hal::Frame empty;
  std::vector<uint8_t> out;
  auto r = enc.encode(empty, {false, 640, 480, 85}, {}, out);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, EINVAL);
  EXPECT_FALSE(enc.encode(empty, {false, 641, 480, 85}, {}, out));
}

TEST(UvcEncoder, Nv12AndGreyCamerasConvert) {
  // NV12 640×480, Y 100 and neutral chroma: YUYV at 320×240 comes out Y 100 ± 1, U = V = 128 ± 1.
  const int w = 640, h = 480;
  std::vector<uint8_t> nv12(size_t(w) * h * 3 / 2, 128);
  std::fill_n(nv12.begin(), size_t(w) * h, uint8_t(100));
  auto f = native_frame(hal::PixelFormat::kNv12, w, h, nv12);
  UvcFrameEncoder enc;
  std::vector<uint8_t> out;
  ASSERT_TRUE(enc.encode(*f, {false, 320, 240, 85}, {}, out));
  ASSERT_EQ(out.size(), 320u * 240 * 2);
  for (size_t i = 0; i < out.size(); i += 2) {
    ASSERT_NEAR(int(out[i]), 100, 1) << i;
    ASSERT_NEAR(int(out[i + 1]), 128, 1) << i;
  }
  // A luma-only frame (the replay camera's grey files): Y = 16 + 219·g/255 (g = 200 → 188).
  std::vector<uint8_t> grey(size_t(w) * h, 200);
  hal::Frame g;
  g.luma = {grey.data(), w, h, w};
  ASSERT_TRUE(enc.encode(g, {false, w, h, 85}, {}, out));
  EXPECT_EQ(int(out[0]), (220 * 200 + 128) / 256 + 16);
  EXPECT_EQ(int(out[1]), 128);
}
