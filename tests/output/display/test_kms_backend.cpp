// The kms backend without a DRM device: it must fail loudly, never "succeed" on a non-KMS node
// (GBM on /dev/null initialises but cannot allocate: a successful init would prove nothing).
#include <gtest/gtest.h>

#include <filesystem>

#include "facet/output/display/kms_backend.h"

namespace facet::output::display {
namespace {

TEST(KmsBackend, ANonKmsNodeIsRejectedAtOpen) {
  KmsOptions o;
  o.device = "/dev/null";
  auto b = KmsBackend::create(o);
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().message.find("/dev/null"), std::string::npos) << b.error().message;
}

TEST(KmsBackend, NoCardsIsEnodev) {
  if (std::filesystem::exists("/dev/dri")) GTEST_SKIP() << "this machine has /dev/dri";
  auto b = KmsBackend::create({});
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error().code, ENODEV);
}

}  // namespace
}  // namespace facet::output::display
