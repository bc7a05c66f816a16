#pragma once
// The NCM link: its addresses, its re-announcement to a PC that missed it, and a minimal DHCP server (RFC 2131/2132) for the one PC on it
// (DESIGN §4): the device is 169.254.77.1/16 and every client gets 169.254.77.2, with no router
// and no DNS (the PC keeps its own default route). Messages answered: DISCOVER → OFFER,
// REQUEST → ACK (NAK when it asks for another address), INFORM → ACK without an address;
// RELEASE, DECLINE and anything malformed get no reply.
// Why not Debian's dnsmasq/udhcpd: one more daemon and config file on the image for a single
// fixed lease; the parser below is bounded by the packet length at every read (tests feed it
// truncated and hostile packets).
// Thread safety: dhcp_reply and LinkAnnouncer are not shared; DhcpServer and LinkWatch run their
// own threads.

#include <array>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "facet/hal/error.h"

namespace facet::output::usb {

using Ipv4 = std::array<uint8_t, 4>;
inline constexpr Ipv4 kDeviceIp{169, 254, 77, 1};
inline constexpr Ipv4 kHostIp{169, 254, 77, 2};
inline constexpr Ipv4 kNetmask{255, 255, 0, 0};
inline constexpr int kPrefixLength = 16;
inline constexpr const char* kHostIpText = "169.254.77.2";

struct DhcpLease {
  Ipv4 server = kDeviceIp, client = kHostIp, netmask = kNetmask;
  uint32_t lease_s = 86400;
};

// DHCP message types (option 53).
enum class DhcpType : uint8_t { kDiscover = 1, kOffer = 2, kRequest = 3, kDecline = 4, kAck = 5, kNak = 6, kRelease = 7, kInform = 8 };

// The reply to one BOOTREQUEST (the UDP payload), or nullopt when none is due.
std::optional<std::vector<uint8_t>> dhcp_reply(std::span<const uint8_t> request, const DhcpLease& lease);

// Sets `ifname` up with address/prefix (SIOCSIFADDR, SIOCSIFNETMASK, SIOCSIFFLAGS). Errors name it.
Result<void> configure_interface(const std::string& ifname, const Ipv4& address, int prefix_length);

// Why the device re-announces its link: the PC's cdc_ncm can miss the device's connection
// notification. In Linux 6.1's usbnet (drivers/net/usb/usbnet.c), usbnet_open submits the status URB
// before it sets EVENT_DEV_OPEN, and __handle_link_change returns early while that bit is clear,
// leaving EVENT_LINK_CARRIER_ON set and the carrier off; f_ncm's notification was already queued
// (sent when the PC chose the data interface), so it arrives at once, and if the PC's kernel worker
// runs before the opener sets the bit the PC's link stays NO-CARRIER until the device notifies
// again. Seen in the emulated board under load: carrier 0 for 40 s, no DHCP. f_ncm notifies on
// every open and close of the device's interface, so a down/up of it makes the PC read the
// connection again; an open link on the PC answers within a second (IPv6 DAD and MLD, DHCP).
//
// LinkAnnouncer decides when, from what the device sees of its own interface: while it has a
// carrier (the PC selected NCM's data interface) and no frame has arrived from the PC since, it
// asks for a re-announcement after `first_s` of silence, then after waits doubling up to
// `max_wait_s` and staying there (the device cannot see when the PC opens its link, so it keeps
// asking); a frame from the PC stops it until the carrier drops (a new link starts over). A PC
// whose link is simply down (no network manager) costs a down/up of an idle link every
// `max_wait_s`; an open PC link sends within a second of its carrier, and answers facetd's ARP.
class LinkAnnouncer {
 public:
  struct Options {
    double first_s = 2.0;      // seconds of silence before the first re-announcement
    double max_wait_s = 16.0;  // the longest wait between two (2, 6, 14, 30, 46 s...)
  };
  LinkAnnouncer() : LinkAnnouncer(Options{}) {}
  explicit LinkAnnouncer(Options o) : o_(o), wait_s_(o.first_s) {}
  // One look at the interface at `now_s` (any monotonic clock, seconds): its carrier and its
  // received-frame counter. True when the link should be re-announced now.
  bool step(double now_s, bool carrier, uint64_t rx_frames);
  int count() const { return count_; }  // re-announcements asked for on the current link
  bool heard() const { return heard_; }  // a frame arrived from the PC on the current link

 private:
  Options o_;
  bool up_ = false, heard_ = false;
  double since_s_ = 0, wait_s_;
  uint64_t rx0_ = 0;
  int count_ = 0;
};

// Takes `ifname` down and up again (SIOCSIFFLAGS; its addresses stay). Errors name it.
Result<void> cycle_interface(const std::string& ifname);

// Runs a LinkAnnouncer on `ifname` once a second (/sys/class/net/<ifname>/carrier and
// statistics/rx_packets) and cycles the interface when it says so. `report` (called on the watch's
// thread) gets one line per re-announcement or failed cycle, for the caller's log.
class LinkWatch {
 public:
  using Report = std::function<void(bool failed, const std::string& line)>;
  LinkWatch(std::string ifname, Report report, LinkAnnouncer::Options o = {});
  ~LinkWatch();  // stops and joins within a second
  uint64_t announcements() const { return announcements_; }

 private:
  void run();
  std::string ifname_;
  Report report_;
  LinkAnnouncer announcer_;
  std::atomic<uint64_t> announcements_{0};
  std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::thread thread_;
};

// UDP port 67 on one interface (SO_BINDTODEVICE), replies broadcast to port 68.
class DhcpServer {
 public:
  explicit DhcpServer(DhcpLease lease = {}) : lease_(lease) {}
  ~DhcpServer();  // stop()
  Result<void> start(const std::string& ifname);
  void stop();
  uint64_t replies() const { return replies_; }

 private:
  void run();
  DhcpLease lease_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> replies_{0};
  std::thread thread_;
};

}  // namespace facet::output::usb
