// Pixel conversions: YUYV and NV12 with padded strides, MJPEG via libjpeg-turbo, with hard-coded
// expected bytes, and the bad inputs (short buffers, odd widths, corrupt and truncated JPEG) that
// must give a clear Error.

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "facet/hal/convert.h"
#include "jpeg_fixtures.h"

namespace facet::hal {
namespace {

using test_jpeg::kColourJpeg;
using test_jpeg::kGreyJpeg;

PlaneOut out(std::vector<uint8_t>& v, int stride) { return {v.data(), v.size(), stride}; }

TEST(Convert, YuyvToLumaHonoursStride) {
  // 4x2 pixels, rows padded to 12 bytes (8 used): Y0 U Y1 V ...
  const std::vector<uint8_t> src = {
      10, 128, 20, 129, 30, 130, 40, 131, 0xEE, 0xEE, 0xEE, 0xEE,  //
      50, 1,   60, 2,   70, 3,   80, 4,   0xEE, 0xEE, 0xEE, 0xEE,
  };
  std::vector<uint8_t> dst(6 * 2, 0xAA);  // stride 6 > width 4: padding must stay untouched
  ASSERT_TRUE(yuyv_to_luma(src, 4, 2, 12, out(dst, 6)));
  const std::vector<uint8_t> want = {10, 20, 30, 40, 0xAA, 0xAA, 50, 60, 70, 80, 0xAA, 0xAA};
  EXPECT_EQ(dst, want);
}

TEST(Convert, YuyvRejectsBadInput) {
  std::vector<uint8_t> src(8 * 2), dst(16);
  auto odd = yuyv_to_luma(src, 3, 2, 6, out(dst, 3));
  ASSERT_FALSE(odd);
  EXPECT_EQ(odd.error().code, EINVAL);
  EXPECT_NE(odd.error().message.find("even"), std::string::npos) << odd.error().message;
  // Source one byte short of 2 rows at stride 8 (the last row needs its 8 bytes).
  std::vector<uint8_t> short_src(15);
  auto s = yuyv_to_luma(short_src, 4, 2, 8, out(dst, 4));
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find("too short"), std::string::npos) << s.error().message;
  // Stride smaller than a row.
  EXPECT_FALSE(yuyv_to_luma(src, 4, 2, 6, out(dst, 4)));
  // Destination too small.
  std::vector<uint8_t> tiny(7);
  EXPECT_FALSE(yuyv_to_luma(src, 4, 2, 8, out(tiny, 4)));
}

TEST(Convert, Nv12ToLumaCopiesYRows) {
  // 3x2 Y plane with stride 4, then the UV plane (which must not leak into the luma).
  const std::vector<uint8_t> src = {1, 2, 3, 0xEE, 4, 5, 6, 0xEE, 100, 101, 102, 103};
  std::vector<uint8_t> dst(3 * 2);
  ASSERT_TRUE(nv12_to_luma(src, 3, 2, 4, out(dst, 3)));
  EXPECT_EQ(dst, (std::vector<uint8_t>{1, 2, 3, 4, 5, 6}));
  EXPECT_FALSE(nv12_to_luma(std::span<const uint8_t>(src.data(), 6), 3, 2, 4, out(dst, 3)));
  EXPECT_FALSE(nv12_to_luma(src, 0, 2, 4, out(dst, 3)));
}

TEST(Convert, MjpegGreyToLuma) {
  JpegDecoder dec;
  auto hdr = dec.header(kGreyJpeg);
  ASSERT_TRUE(hdr) << hdr.error().to_string();
  EXPECT_EQ(hdr->width, 16);
  EXPECT_EQ(hdr->height, 8);
  std::vector<uint8_t> dst(20 * 8, 0xAA);
  ASSERT_TRUE(dec.to_luma(kGreyJpeg, 16, 8, out(dst, 20)));
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 20; ++x) {
      uint8_t want = x < 8 ? 40 : x < 16 ? 200 : 0xAA;
      ASSERT_EQ(dst[size_t(y * 20 + x)], want) << "at " << x << "," << y;
    }
  }
}

TEST(Convert, MjpegColourToLumaAndBgr) {
  JpegDecoder dec;
  std::vector<uint8_t> luma(16 * 16);
  ASSERT_TRUE(dec.to_luma(kColourJpeg, 16, 16, out(luma, 16)));
  EXPECT_EQ(luma[0], 128);
  EXPECT_EQ(luma[7 * 16 + 15], 128);
  EXPECT_EQ(luma[8 * 16], 16);
  EXPECT_EQ(luma[15 * 16 + 15], 16);
  std::vector<uint8_t> bgr(16 * 16 * 3);
  ASSERT_TRUE(dec.to_bgr(kColourJpeg, 16, 16, out(bgr, 48)));
  EXPECT_EQ((std::vector<uint8_t>(bgr.begin(), bgr.begin() + 3)), (std::vector<uint8_t>{128, 128, 128}));
  EXPECT_EQ((std::vector<uint8_t>(bgr.end() - 3, bgr.end())), (std::vector<uint8_t>{16, 16, 16}));
}

TEST(Convert, MjpegBadInputsGiveErrors) {
  JpegDecoder dec;
  std::vector<uint8_t> dst(16 * 16);
  // Not a JPEG at all.
  const std::vector<uint8_t> junk(200, 0x5A);
  auto j = dec.to_luma(junk, 16, 8, out(dst, 16));
  ASSERT_FALSE(j);
  EXPECT_EQ(j.error().code, EBADMSG);
  EXPECT_NE(j.error().message.find("SOI"), std::string::npos) << j.error().message;
  // Empty.
  EXPECT_FALSE(dec.to_luma({}, 16, 8, out(dst, 16)));
  // Truncated: the header survives, the entropy-coded data does not.
  for (size_t keep : {sizeof kGreyJpeg - 2, sizeof kGreyJpeg / 2 + 40, size_t(20)}) {
    auto t = dec.to_luma(std::span<const uint8_t>(kGreyJpeg, keep), 16, 8, out(dst, 16));
    ASSERT_FALSE(t) << "kept " << keep << " bytes";
    EXPECT_EQ(t.error().code, EBADMSG) << t.error().to_string();
  }
  // Corrupt entropy data (bytes flipped after the headers).
  std::vector<uint8_t> bad(kColourJpeg, kColourJpeg + sizeof kColourJpeg);
  for (size_t i = bad.size() - 40; i < bad.size() - 2; ++i) bad[i] = 0xFF;
  std::vector<uint8_t> big(16 * 16);
  auto c = dec.to_luma(bad, 16, 16, out(big, 16));
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, EBADMSG) << c.error().to_string();
  // Size other than the one negotiated.
  auto sz = dec.to_luma(kGreyJpeg, 32, 8, out(big, 32));
  ASSERT_FALSE(sz);
  EXPECT_EQ(sz.error().code, EINVAL);
  EXPECT_NE(sz.error().message.find("16x8"), std::string::npos) << sz.error().message;
  // Destination too small.
  std::vector<uint8_t> tiny(10);
  EXPECT_FALSE(dec.to_luma(kGreyJpeg, 16, 8, out(tiny, 16)));
  // The decoder still works after all that.
  EXPECT_TRUE(dec.to_luma(kGreyJpeg, 16, 8, out(dst, 16)));
}

TEST(Convert, NativeLumaInPlaceOrConverted) {
  JpegDecoder dec;
  std::vector<uint8_t> scratch(16 * 8);
  const std::vector<uint8_t> grey = {1, 2, 0xEE, 3, 4, 0xEE};
  auto g = native_luma(PixelFormat::kGrey, grey, 2, 2, 3, out(scratch, 2), dec);
  ASSERT_TRUE(g) << g.error().to_string();
  EXPECT_EQ(g->data, grey.data()) << "grey is read in place";
  EXPECT_EQ(g->stride, 3);
  EXPECT_EQ(g->at(1, 1), 4);
  auto short_grey = native_luma(PixelFormat::kNv12, std::span<const uint8_t>(grey.data(), 4), 2, 2, 3, out(scratch, 2), dec);
  ASSERT_FALSE(short_grey);
  EXPECT_EQ(short_grey.error().code, EIO);
  auto m = native_luma(PixelFormat::kMjpeg, kGreyJpeg, 16, 8, 0, out(scratch, 16), dec);
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(m->data, scratch.data());
  EXPECT_EQ(m->at(8, 0), 200);
  EXPECT_FALSE(native_luma(PixelFormat::kBgr, grey, 2, 2, 3, out(scratch, 2), dec));
}

TEST(Convert, BgrToLumaMatchesOpenCvsGrey) {
  // 7 × 5 random pixels, rows padded to 24 bytes: every output equals cvtColor(BGR2GRAY)'s.
  const int w = 7, h = 5, stride = 24;
  std::vector<uint8_t> bgr(size_t(stride) * h, 0xEE);
  std::mt19937 rng(5);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < 3 * w; ++x) bgr[size_t(y * stride + x)] = uint8_t(rng());
  std::vector<uint8_t> luma(size_t(w) * h);
  ASSERT_TRUE(bgr_to_luma(bgr, w, h, stride, out(luma, w)));
  cv::Mat expected;
  cv::cvtColor(cv::Mat(h, w, CV_8UC3, bgr.data(), stride), expected, cv::COLOR_BGR2GRAY);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_EQ(luma[size_t(y * w + x)], expected.at<uint8_t>(y, x)) << x << "," << y;
  // Pure blue, green and red: 29, 150, 76 (BT.601 weights 0.114, 0.587, 0.299).
  const std::vector<uint8_t> primaries = {255, 0, 0, 0, 255, 0, 0, 0, 255};
  std::vector<uint8_t> p(3);
  JpegDecoder dec;
  auto v = native_luma(PixelFormat::kBgr, primaries, 3, 1, 9, out(p, 3), dec);
  ASSERT_TRUE(v) << v.error().to_string();
  EXPECT_EQ(v->at(0, 0), 29);
  EXPECT_EQ(v->at(1, 0), 150);
  EXPECT_EQ(v->at(2, 0), 76);
  // A row shorter than 3 × width is refused, naming the format.
  auto short_row = bgr_to_luma(std::span<const uint8_t>(primaries.data(), 8), 3, 1, 9, out(p, 3));
  ASSERT_FALSE(short_row);
  EXPECT_NE(short_row.error().message.find("bgr:"), std::string::npos);
}

}  // namespace
}  // namespace facet::hal
