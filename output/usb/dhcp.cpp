#include "facet/output/usb/dhcp.h"

#include <arpa/inet.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>

namespace facet::output::usb {
namespace {

// BOOTP fixed header (RFC 2131 §2): op htype hlen hops xid(4) secs(2) flags(2) ciaddr yiaddr
// siaddr giaddr (4 each) chaddr(16) sname(64) file(128), then the magic cookie and options.
constexpr size_t kOptionsAt = 240;
constexpr uint8_t kCookie[4] = {99, 130, 83, 99};
enum : uint8_t {
  kOptPad = 0, kOptSubnet = 1, kOptRequestedIp = 50, kOptLease = 51, kOptType = 53, kOptServerId = 54, kOptEnd = 255,
};

struct Parsed {
  uint8_t type = 0;
  std::optional<Ipv4> requested;
  std::optional<Ipv4> server_id;
};

// Walks the options, never past the packet. False for a malformed packet.
bool parse_options(std::span<const uint8_t> p, Parsed& out) {
  size_t i = kOptionsAt;
  while (i < p.size()) {
    uint8_t code = p[i++];
    if (code == kOptPad) continue;
    if (code == kOptEnd) return out.type != 0;
    if (i >= p.size()) return false;
    size_t len = p[i++];
    if (i + len > p.size()) return false;
    const uint8_t* v = &p[i];
    if (code == kOptType && len == 1) out.type = v[0];
    if (code == kOptRequestedIp && len == 4) out.requested = Ipv4{v[0], v[1], v[2], v[3]};
    if (code == kOptServerId && len == 4) out.server_id = Ipv4{v[0], v[1], v[2], v[3]};
    i += len;
  }
  return false;  // no End option
}

void opt(std::vector<uint8_t>& b, uint8_t code, std::initializer_list<uint8_t> v) {
  b.push_back(code);
  b.push_back(uint8_t(v.size()));
  b.insert(b.end(), v);
}
void opt_ip(std::vector<uint8_t>& b, uint8_t code, const Ipv4& ip) { opt(b, code, {ip[0], ip[1], ip[2], ip[3]}); }

// The interface ioctls' socket, after the name's check; the caller closes it.
Result<int> interface_socket(const std::string& ifname) {
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) return fail(EINVAL, "usb ncm: bad interface name '" + ifname + "'");
  int s = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (s < 0) return fail(errno, std::string("usb ncm: socket: ") + std::strerror(errno));
  return s;
}

// Sets or clears IFF_UP on `ifname` (SIOCGIFFLAGS, SIOCSIFFLAGS); false with errno on failure.
bool set_interface_up(int s, const std::string& ifname, bool up) {
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, ifname.c_str(), IFNAMSIZ - 1);
  if (::ioctl(s, SIOCGIFFLAGS, &ifr) != 0) return false;
  ifr.ifr_flags = up ? short(ifr.ifr_flags | IFF_UP) : short(ifr.ifr_flags & ~IFF_UP);
  return ::ioctl(s, SIOCSIFFLAGS, &ifr) == 0;
}

}  // namespace

std::optional<std::vector<uint8_t>> dhcp_reply(std::span<const uint8_t> q, const DhcpLease& lease) {
  if (q.size() < kOptionsAt + 1) return std::nullopt;
  if (q[0] != 1 || q[1] != 1 || q[2] != 6) return std::nullopt;  // BOOTREQUEST, Ethernet, 6-byte MAC
  if (std::memcmp(&q[236], kCookie, 4) != 0) return std::nullopt;
  Parsed m;
  if (!parse_options(q, m)) return std::nullopt;
  DhcpType reply;
  bool give_address = true;
  switch (DhcpType(m.type)) {
    case DhcpType::kDiscover: reply = DhcpType::kOffer; break;
    case DhcpType::kRequest:
      // A REQUEST for another server's offer is not ours to answer.
      if (m.server_id && *m.server_id != lease.server) return std::nullopt;
      reply = (!m.requested || *m.requested == lease.client) ? DhcpType::kAck : DhcpType::kNak;
      // INIT-REBOOT/RENEW carry the address in ciaddr instead.
      if (!m.requested && !(q[12] == 0 && q[13] == 0 && q[14] == 0 && q[15] == 0) &&
          !std::equal(q.begin() + 12, q.begin() + 16, lease.client.begin()))
        reply = DhcpType::kNak;
      break;
    case DhcpType::kInform:
      reply = DhcpType::kAck;
      give_address = false;
      break;
    default: return std::nullopt;  // RELEASE, DECLINE, server messages
  }
  std::vector<uint8_t> b(kOptionsAt, 0);
  b[0] = 2;  // BOOTREPLY
  b[1] = 1;
  b[2] = 6;
  std::memcpy(&b[4], &q[4], 4);     // xid
  std::memcpy(&b[10], &q[10], 2);   // flags (broadcast bit)
  std::memcpy(&b[12], &q[12], 4);   // ciaddr
  if (reply != DhcpType::kNak && give_address) std::memcpy(&b[16], lease.client.data(), 4);  // yiaddr
  std::memcpy(&b[20], lease.server.data(), 4);  // siaddr
  std::memcpy(&b[24], &q[24], 4);   // giaddr
  std::memcpy(&b[28], &q[28], 16);  // chaddr
  std::memcpy(&b[236], kCookie, 4);
  opt(b, kOptType, {uint8_t(reply)});
  opt_ip(b, kOptServerId, lease.server);
  if (reply != DhcpType::kNak) {
    if (give_address) {
      const uint32_t t = lease.lease_s;
      opt(b, kOptLease, {uint8_t(t >> 24), uint8_t(t >> 16), uint8_t(t >> 8), uint8_t(t)});
    }
    opt_ip(b, kOptSubnet, lease.netmask);
  }
  b.push_back(kOptEnd);
  while (b.size() < 300) b.push_back(kOptPad);  // BOOTP minimum, some clients insist
  return b;
}

Result<void> configure_interface(const std::string& ifname, const Ipv4& address, int prefix_length) {
  auto sock = interface_socket(ifname);
  if (!sock) return unexpected<Error>(sock.error());
  const int s = *sock;
  auto set = [&](unsigned long req, const Ipv4& ip, const char* what) -> Result<void> {
    ifreq ifr{};
    std::strncpy(ifr.ifr_name, ifname.c_str(), IFNAMSIZ - 1);
    auto* sin = reinterpret_cast<sockaddr_in*>(&ifr.ifr_addr);
    sin->sin_family = AF_INET;
    std::memcpy(&sin->sin_addr, ip.data(), 4);
    if (::ioctl(s, req, &ifr) != 0) {
      int e = errno;
      return fail(e, "usb ncm: " + std::string(what) + " on '" + ifname + "': " + std::strerror(e));
    }
    return {};
  };
  uint32_t mask = prefix_length <= 0 ? 0 : ~uint32_t(0) << (32 - prefix_length);
  Ipv4 m{uint8_t(mask >> 24), uint8_t(mask >> 16), uint8_t(mask >> 8), uint8_t(mask)};
  Result<void> r = set(SIOCSIFADDR, address, "set address");
  if (r) r = set(SIOCSIFNETMASK, m, "set netmask");
  if (r && !set_interface_up(s, ifname, true)) {
    int e = errno;
    r = fail(e, "usb ncm: bring '" + ifname + "' up: " + std::strerror(e));
  }
  ::close(s);
  return r;
}

bool LinkAnnouncer::step(double now_s, bool carrier, uint64_t rx_frames) {
  if (!carrier) {
    up_ = heard_ = false;
    count_ = 0;
    wait_s_ = o_.first_s;
    return false;
  }
  if (!up_) {
    up_ = true;
    since_s_ = now_s;
    rx0_ = rx_frames;
    return false;
  }
  if (heard_ || rx_frames != rx0_) {
    heard_ = true;
    return false;
  }
  if (now_s - since_s_ < wait_s_) return false;
  ++count_;
  since_s_ = now_s;
  wait_s_ = std::min(2 * wait_s_, o_.max_wait_s);
  return true;
}

Result<void> cycle_interface(const std::string& ifname) {
  auto sock = interface_socket(ifname);
  if (!sock) return unexpected<Error>(sock.error());
  const int s = *sock;
  Result<void> r;
  if (!set_interface_up(s, ifname, false) || !set_interface_up(s, ifname, true)) {
    int e = errno;
    r = fail(e, "usb ncm: cycle '" + ifname + "' down and up: " + std::strerror(e));
  }
  ::close(s);
  return r;
}

LinkWatch::LinkWatch(std::string ifname, Report report, LinkAnnouncer::Options o)
    : ifname_(std::move(ifname)), report_(std::move(report)), announcer_(o), thread_([this] { run(); }) {}

LinkWatch::~LinkWatch() {
  {
    std::lock_guard lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void LinkWatch::run() {
  const std::string dir = "/sys/class/net/" + ifname_;
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_lock lock(mu_);
  while (!cv_.wait_for(lock, std::chrono::seconds(1), [this] { return stop_; })) {
    int carrier = 0;
    uint64_t rx = 0;
    std::ifstream(dir + "/carrier") >> carrier;  // unreadable while down: no carrier
    std::ifstream(dir + "/statistics/rx_packets") >> rx;
    double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!announcer_.step(now, carrier == 1, rx)) continue;
    if (auto r = cycle_interface(ifname_); !r) {
      if (report_) report_(true, r.error().message);
      continue;
    }
    ++announcements_;
    if (report_)
      report_(false, "usb ncm: no frame from the PC on " + ifname_ + " since its link came up; link re-announced (" +
                         std::to_string(announcer_.count()) + ")");
  }
}

DhcpServer::~DhcpServer() { stop(); }

Result<void> DhcpServer::start(const std::string& ifname) {
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return fail(errno, std::string("dhcp: socket: ") + std::strerror(errno));
  int one = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  ::setsockopt(fd_, SOL_SOCKET, SO_BROADCAST, &one, sizeof one);
  if (::setsockopt(fd_, SOL_SOCKET, SO_BINDTODEVICE, ifname.c_str(), socklen_t(ifname.size())) != 0) {
    int e = errno;
    ::close(fd_);
    fd_ = -1;
    return fail(e, "dhcp: bind to device '" + ifname + "': " + std::strerror(e));
  }
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(67);
  a.sin_addr.s_addr = htonl(INADDR_ANY);
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    int e = errno;
    ::close(fd_);
    fd_ = -1;
    return fail(e, "dhcp: bind UDP port 67 on '" + ifname + "': " + std::strerror(e));
  }
  stop_ = false;
  thread_ = std::thread([this] { run(); });
  return {};
}

void DhcpServer::stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void DhcpServer::run() {
  std::vector<uint8_t> buf(1500);
  while (!stop_) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
    if (n <= 0) continue;
    auto reply = dhcp_reply({buf.data(), size_t(n)}, lease_);
    if (!reply) continue;
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(68);
    to.sin_addr.s_addr = htonl(INADDR_BROADCAST);  // the client has no address yet
    if (::sendto(fd_, reply->data(), reply->size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof to) > 0) ++replies_;
  }
}

}  // namespace facet::output::usb
