#pragma once
// The NCM link's addresses and a minimal DHCP server (RFC 2131/2132) for the one PC on it
// (DESIGN §4): the device is 169.254.77.1/16 and every client gets 169.254.77.2, with no router
// and no DNS (the PC keeps its own default route). Messages answered: DISCOVER → OFFER,
// REQUEST → ACK (NAK when it asks for another address), INFORM → ACK without an address;
// RELEASE, DECLINE and anything malformed get no reply.
// Why not Debian's dnsmasq/udhcpd: one more daemon and config file on the image for a single
// fixed lease; the parser below is bounded by the packet length at every read (tests feed it
// truncated and hostile packets).
// Thread safety: dhcp_reply is pure; DhcpServer runs its own thread.

#include <array>
#include <atomic>
#include <cstdint>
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
