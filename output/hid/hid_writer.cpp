#include <fcntl.h>
#include <poll.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "facet/output/hid.h"

namespace facet::output::hid {
namespace {

class SystemFdOps final : public FdOps {
 public:
  ssize_t write(int fd, const void* buf, size_t n) override { return ::write(fd, buf, n); }
  int poll_out(int fd) override {
    pollfd p{fd, POLLOUT, 0};
    int r = ::poll(&p, 1, 0);
    if (r <= 0) return r;
    if (p.revents & (POLLERR | POLLNVAL)) return -1;
    return (p.revents & POLLOUT) ? 1 : 0;
  }
};

}  // namespace

FdOps& system_fd_ops() {
  static SystemFdOps ops;
  return ops;
}

HidWriter::HidWriter(int fd, bool own_fd, FdOps& ops) : fd_(fd), own_fd_(own_fd), ops_(ops) {}

HidWriter::~HidWriter() {
  if (own_fd_ && fd_ >= 0) ::close(fd_);
}

Result<std::unique_ptr<HidWriter>> HidWriter::open(const std::string& path) {
  struct stat st {};
  int flags = O_WRONLY | O_NONBLOCK | O_CLOEXEC;
  // A character device (/dev/hidgN) or FIFO is opened as is; anything else is a regular file.
  if (::stat(path.c_str(), &st) != 0 || S_ISREG(st.st_mode)) flags |= O_CREAT | O_TRUNC;
  int fd = ::open(path.c_str(), flags, 0644);
  if (fd < 0) return fail(errno, "hid: cannot open '" + path + "': " + std::strerror(errno));
  return std::make_unique<HidWriter>(fd, true);
}

Result<void> HidWriter::write(std::span<const uint8_t> report) {
  if (host_gone_) {
    int r = ops_.poll_out(fd_);
    if (r <= 0) {
      // Not writable yet (or poll failed): the host is still away; drop without blocking.
      ++counters_.dropped_host_gone;
      return {};
    }
  }
  ssize_t n = ops_.write(fd_, report.data(), report.size());
  if (n == ssize_t(report.size())) {
    host_gone_ = false;
    ++counters_.written;
    return {};
  }
  if (n >= 0) {
    ++counters_.errors;
    return fail(EIO, "hid: short write of " + std::to_string(n) + " of " +
                         std::to_string(report.size()) + " bytes");
  }
  int e = errno;
  if (e == EAGAIN || e == EWOULDBLOCK) {
    ++counters_.dropped_busy;
    return {};
  }
  if (e == ESHUTDOWN) {
    host_gone_ = true;
    ++counters_.dropped_host_gone;
    return {};
  }
  ++counters_.errors;
  return fail(e, std::string("hid: write failed: ") + std::strerror(e));
}

}  // namespace facet::output::hid
