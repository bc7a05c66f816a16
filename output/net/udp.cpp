#include "udp.h"

#include <arpa/inet.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace facet::output {

UdpSocket::~UdpSocket() { close(); }

void UdpSocket::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

Result<sockaddr_in> UdpSocket::address(const std::string& ip, uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (inet_pton(AF_INET, ip.c_str(), &a.sin_addr) != 1)
    return fail(EINVAL, "udp: '" + ip + "' is not an IPv4 address");
  return a;
}

Result<void> UdpSocket::open(const std::string& bind_ip, uint16_t bind_port) {
  close();
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) return fail(errno, std::string("udp: socket: ") + std::strerror(errno));
  if (!bind_ip.empty()) {
    auto a = address(bind_ip, bind_port);
    if (!a) {
      close();
      return unexpected<Error>(a.error());
    }
    // No SO_REUSEADDR: UDP needs none to rebind after a restart, and with it two programs on one
    // machine could share the port and take each other's datagrams; a port in use is an error.
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&*a), sizeof *a) != 0) {
      int e = errno;
      close();
      return fail(e, "udp: cannot bind " + bind_ip + ":" + std::to_string(bind_port) + ": " +
                         std::strerror(e));
    }
  }
  return {};
}

Result<void> UdpSocket::check_route(const sockaddr_in& to) {
  int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return fail(errno, std::string("udp: socket: ") + std::strerror(errno));
  int e = ::connect(fd, reinterpret_cast<const sockaddr*>(&to), sizeof to) == 0 ? 0 : errno;
  ::close(fd);
  if (e == ENETUNREACH || e == EHOSTUNREACH) return fail(e, std::string("no route: ") + std::strerror(e));
  return {};
}

uint16_t UdpSocket::local_port() const {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  if (fd_ < 0 || ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n) != 0) return 0;
  return ntohs(a.sin_port);
}

Result<void> UdpSocket::send_to(const sockaddr_in& to, std::span<const uint8_t> data) {
  if (fd_ < 0) return fail(EBADF, "udp: send on a closed socket");
  ssize_t n = ::sendto(fd_, data.data(), data.size(), MSG_DONTWAIT,
                       reinterpret_cast<const sockaddr*>(&to), sizeof to);
  if (n < 0) return fail(errno, std::string("udp: sendto: ") + std::strerror(errno));
  if (size_t(n) != data.size()) return fail(EMSGSIZE, "udp: datagram truncated");
  return {};
}

Result<size_t> UdpSocket::receive(std::span<uint8_t> buf, sockaddr_in* from) {
  if (fd_ < 0) return fail(EBADF, "udp: receive on a closed socket");
  sockaddr_in a{};
  socklen_t n = sizeof a;
  ssize_t r = ::recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&a), &n);
  if (r < 0) return fail(errno, std::string("udp: recvfrom: ") + std::strerror(errno));
  if (from) *from = a;
  return size_t(r);
}

}  // namespace facet::output
