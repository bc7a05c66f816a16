#pragma once
// UdpSocket: a non-blocking IPv4 UDP socket for the network sinks (private to output/).
// Owns its fd. Single-threaded.

#include <netinet/in.h>

#include <cstdint>
#include <span>
#include <string>

#include "facet/hal/error.h"

namespace facet::output {

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  // Creates the socket; binds to bind_ip:bind_port when bind_ip is non-empty (port 0 = any).
  Result<void> open(const std::string& bind_ip = "", uint16_t bind_port = 0);
  void close();
  bool is_open() const { return fd_ >= 0; }
  uint16_t local_port() const;

  static Result<sockaddr_in> address(const std::string& ip, uint16_t port);
  // Whether the kernel has a route to `to` (a connect() on a scratch socket; nothing is sent):
  // ENETUNREACH / EHOSTUNREACH when it has none; other refusals are left to the first send.
  static Result<void> check_route(const sockaddr_in& to);
  // One datagram; EAGAIN/ENOBUFS/ECONNREFUSED come back as errors for the caller to count.
  Result<void> send_to(const sockaddr_in& to, std::span<const uint8_t> data);
  // One pending datagram into `buf` (returns its size), or EAGAIN when none is waiting.
  Result<size_t> receive(std::span<uint8_t> buf, sockaddr_in* from);

 private:
  int fd_ = -1;
};

}  // namespace facet::output
