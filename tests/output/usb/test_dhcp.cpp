// The NCM link's DHCP answers, from packets built here field by field (RFC 2131/2132).
#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <thread>

#include "facet/output/usb/dhcp.h"

using namespace facet::output::usb;

namespace {

const uint8_t kMac[6] = {0x02, 0xfa, 0xce, 0x4c, 0xf0, 0x35};

std::vector<uint8_t> request(uint8_t type, std::vector<std::vector<uint8_t>> extra = {}, uint32_t xid = 0x11223344) {
  std::vector<uint8_t> b(240, 0);
  b[0] = 1;  // BOOTREQUEST
  b[1] = 1;
  b[2] = 6;
  b[4] = uint8_t(xid >> 24), b[5] = uint8_t(xid >> 16), b[6] = uint8_t(xid >> 8), b[7] = uint8_t(xid);
  b[10] = 0x80;  // broadcast flag
  std::copy(kMac, kMac + 6, b.begin() + 28);
  b[236] = 99, b[237] = 130, b[238] = 83, b[239] = 99;
  b.insert(b.end(), {53, 1, type});
  for (auto& o : extra) b.insert(b.end(), o.begin(), o.end());
  b.push_back(255);
  return b;
}

// Options of a reply, by code (independent walk).
std::map<int, std::vector<uint8_t>> options(const std::vector<uint8_t>& r) {
  std::map<int, std::vector<uint8_t>> m;
  for (size_t i = 240; i < r.size();) {
    uint8_t c = r[i++];
    if (c == 0) continue;
    if (c == 255) break;
    uint8_t n = r[i++];
    m[c] = std::vector<uint8_t>(r.begin() + long(i), r.begin() + long(i + n));
    i += n;
  }
  return m;
}

}  // namespace

TEST(Dhcp, DiscoverGetsAnOfferOfTheHostAddress) {
  auto r = dhcp_reply(request(1), {});
  ASSERT_TRUE(r);
  const auto& b = *r;
  ASSERT_GE(b.size(), 300u);
  EXPECT_EQ(b[0], 2);  // BOOTREPLY
  EXPECT_EQ((std::vector<uint8_t>(b.begin() + 4, b.begin() + 8)), (std::vector<uint8_t>{0x11, 0x22, 0x33, 0x44}));
  EXPECT_EQ(b[10], 0x80);
  EXPECT_EQ((std::vector<uint8_t>(b.begin() + 16, b.begin() + 20)), (std::vector<uint8_t>{169, 254, 77, 2}));
  EXPECT_EQ((std::vector<uint8_t>(b.begin() + 20, b.begin() + 24)), (std::vector<uint8_t>{169, 254, 77, 1}));
  EXPECT_EQ((std::vector<uint8_t>(b.begin() + 28, b.begin() + 34)), std::vector<uint8_t>(kMac, kMac + 6));
  auto o = options(b);
  EXPECT_EQ(o[53], std::vector<uint8_t>{2});  // OFFER
  EXPECT_EQ(o[54], (std::vector<uint8_t>{169, 254, 77, 1}));
  EXPECT_EQ(o[1], (std::vector<uint8_t>{255, 255, 0, 0}));
  EXPECT_EQ(o[51], (std::vector<uint8_t>{0, 1, 0x51, 0x80}));  // 86400 s
  EXPECT_FALSE(o.count(3));  // no router: the PC keeps its own default route
  EXPECT_FALSE(o.count(6));  // no DNS
}

TEST(Dhcp, RequestIsAckedOrNakedByTheAddressAsked) {
  auto ack = dhcp_reply(request(3, {{50, 4, 169, 254, 77, 2}, {54, 4, 169, 254, 77, 1}}), {});
  ASSERT_TRUE(ack);
  EXPECT_EQ(options(*ack)[53], std::vector<uint8_t>{5});
  auto nak = dhcp_reply(request(3, {{50, 4, 192, 168, 1, 7}}), {});
  ASSERT_TRUE(nak);
  EXPECT_EQ(options(*nak)[53], std::vector<uint8_t>{6});
  EXPECT_EQ((*nak)[16] | (*nak)[17] | (*nak)[18] | (*nak)[19], 0);  // no address in a NAK
  // Another server's offer being taken: silence.
  EXPECT_FALSE(dhcp_reply(request(3, {{50, 4, 169, 254, 77, 2}, {54, 4, 10, 0, 0, 1}}), {}));
  // Renewal with ciaddr set and no option 50.
  auto renew = request(3);
  renew[12] = 169, renew[13] = 254, renew[14] = 77, renew[15] = 2;
  EXPECT_EQ(options(*dhcp_reply(renew, {}))[53], std::vector<uint8_t>{5});
  renew[15] = 9;
  EXPECT_EQ(options(*dhcp_reply(renew, {}))[53], std::vector<uint8_t>{6});
}

TEST(Dhcp, InformGetsNoAddressReleaseAndDeclineNoReply) {
  auto inf = dhcp_reply(request(8), {});
  ASSERT_TRUE(inf);
  EXPECT_EQ(options(*inf)[53], std::vector<uint8_t>{5});
  EXPECT_EQ((*inf)[16] | (*inf)[17] | (*inf)[18] | (*inf)[19], 0);
  EXPECT_FALSE(options(*inf).count(51));
  EXPECT_FALSE(dhcp_reply(request(7), {}));
  EXPECT_FALSE(dhcp_reply(request(4), {}));
  EXPECT_FALSE(dhcp_reply(request(2), {}));  // a server's message
}

TEST(Dhcp, MalformedPacketsGetNoReply) {
  auto good = request(1);
  ASSERT_TRUE(dhcp_reply(good, {}));
  auto bad = good;
  bad[0] = 2;  // BOOTREPLY
  EXPECT_FALSE(dhcp_reply(bad, {}));
  bad = good;
  bad[2] = 8;  // not a 6-byte MAC
  EXPECT_FALSE(dhcp_reply(bad, {}));
  bad = good;
  bad[237] = 0;  // cookie
  EXPECT_FALSE(dhcp_reply(bad, {}));
  // Truncated at every length: never a reply from a cut packet, never a read past it.
  for (size_t n = 0; n < good.size(); ++n) {
    std::vector<uint8_t> cut(good.begin(), good.begin() + long(n));
    EXPECT_FALSE(dhcp_reply(cut, {})) << n;
  }
  // An option whose length runs past the end.
  bad = good;
  bad.pop_back();
  bad.insert(bad.end(), {50, 200, 1, 2});
  EXPECT_FALSE(dhcp_reply(bad, {}));
  // No message type.
  std::vector<uint8_t> none(good.begin(), good.begin() + 240);
  none.push_back(255);
  EXPECT_FALSE(dhcp_reply(none, {}));
}

// The NCM link's re-announcement schedule (dhcp.h LinkAnnouncer), fed one look a second.
TEST(LinkAnnouncer, ReannouncesASilentLinkWithDoublingWaitsUpToTheLongest) {
  LinkAnnouncer a({.first_s = 2.0, .max_wait_s = 16.0});
  std::vector<int> at;
  for (int t = 0; t <= 80; ++t)
    if (a.step(t, true, 0)) at.push_back(t);
  // Carrier seen at 0 s, silent since: after 2, 4, 8 s, then every 16 s.
  EXPECT_EQ(at, (std::vector<int>{2, 6, 14, 30, 46, 62, 78}));
  EXPECT_EQ(a.count(), 7);
  EXPECT_FALSE(a.heard());
}

TEST(LinkAnnouncer, AFrameFromThePcStopsItUntilTheCarrierDrops) {
  LinkAnnouncer a({.first_s = 3.0, .max_wait_s = 16.0});
  EXPECT_FALSE(a.step(0, true, 7));  // frames counted before this link are not the PC's answer
  EXPECT_FALSE(a.step(1, true, 7));
  EXPECT_FALSE(a.step(2, true, 7));
  EXPECT_TRUE(a.step(3, true, 7));
  EXPECT_FALSE(a.step(4, true, 9));  // the PC answered
  EXPECT_TRUE(a.heard());
  for (int t = 5; t < 100; ++t) EXPECT_FALSE(a.step(t, true, 9)) << t;
  // Unplugged and plugged again: a new link, a new schedule.
  EXPECT_FALSE(a.step(100, false, 9));
  EXPECT_FALSE(a.heard());
  EXPECT_EQ(a.count(), 0);
  EXPECT_FALSE(a.step(101, true, 9));
  EXPECT_FALSE(a.step(103, true, 9));
  EXPECT_TRUE(a.step(104, true, 9));
}

TEST(LinkAnnouncer, NoCarrierNeverAsks) {
  LinkAnnouncer a;
  for (int t = 0; t < 300; ++t) EXPECT_FALSE(a.step(t, false, 0)) << t;
  EXPECT_EQ(a.count(), 0);
}

// The watch itself on an interface that does not exist: no carrier, so it never cycles anything,
// and it stops promptly.
TEST(LinkWatch, AMissingInterfaceIsNeverCycled) {
  std::vector<std::string> lines;
  {
    LinkWatch w("facet-none0", [&](bool, const std::string& l) { lines.push_back(l); }, {.first_s = 0.0, .max_wait_s = 1.0});
    std::this_thread::sleep_for(std::chrono::milliseconds(2500));
    EXPECT_EQ(w.announcements(), 0u);
  }
  EXPECT_TRUE(lines.empty());
}

TEST(LinkWatch, CyclingAMissingInterfaceNamesIt) {
  auto r = cycle_interface("facet-none0");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("facet-none0"), std::string::npos) << r.error().message;
  EXPECT_FALSE(cycle_interface(""));
}
