#pragma once
// Private: the system calls the V4L2 backend makes, behind an interface so that unit tests can put
// a fake driver underneath (there is no /dev/video* on a build machine).
//
// Each function has the contract of the system call it is named after: on failure it returns -1
// (MAP_FAILED for mmap) and sets errno. The backend never calls the raw system calls itself.
// Thread safety: an implementation must allow ioctl() (QBUF from a frame's release on any thread)
// concurrently with poll() on the capture thread, as the kernel does.

#include <poll.h>
#include <sys/types.h>

#include <memory>
#include <string>
#include <vector>

#include "facet/hal/camera.h"
#include "facet/hal/uri.h"

namespace facet::hal {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, size_t length) = 0;
  virtual int poll(pollfd* fds, nfds_t nfds, int timeout_ms) = 0;
};

// The real thing: the Linux system calls (ioctl retried on EINTR).
std::shared_ptr<V4l2Io> system_v4l2_io();

// Opens `uri` (scheme v4l2) on top of `io`. open_camera() uses system_v4l2_io().
Result<std::unique_ptr<Camera>> open_v4l2_camera(const Uri& uri, std::shared_ptr<V4l2Io> io);

// The capture-capable nodes among `paths` (QUERYCAP; output, metadata and m2m-only nodes skipped;
// nodes that exist but may not be opened are listed with the reason).
std::vector<CameraListing> list_v4l2_nodes(V4l2Io& io, const std::vector<std::string>& paths);

}  // namespace facet::hal
