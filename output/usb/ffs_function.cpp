#include "facet/output/usb/ffs_function.h"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <vector>

#include "facet/hal/clock.h"
#include "facet/output/usb/dfu.h"
#include "facet/output/usb/endpoint_write.h"

namespace facet::output::usb {
namespace {

class FdEp0 final : public Ep0Io {
 public:
  explicit FdEp0(int fd) : fd_(fd) {}
  ssize_t read(void* b, size_t n) override { return ::read(fd_, b, n); }
  ssize_t write(const void* b, size_t n) override { return ::write(fd_, b, n); }

 private:
  int fd_;
};

// Sets its flag when the thread function returns, however it returns.
struct ExitFlag {
  std::atomic<bool>& flag;
  ~ExitFlag() { flag = true; }
};

Result<void> write_blob(int fd, const std::vector<uint8_t>& b, const std::string& what, const std::string& path) {
  ssize_t n = ::write(fd, b.data(), b.size());
  if (n == ssize_t(b.size())) return {};
  int e = n < 0 ? errno : EIO;
  return fail(e, "ffs: writing the " + what + " to '" + path + "': " + std::strerror(e) +
                     (e == EINVAL ? " (the kernel refused the blob)" : ""));
}

}  // namespace

FfsFunction::FfsFunction(std::string dir, FfsLayout layout, HeadTracker* ht, ControlHandler* control, DfuHandler* dfu)
    : dir_(std::move(dir)), layout_(layout), ht_(ht), control_(control), dfu_(dfu) {}

FfsFunction::~FfsFunction() { stop(); }

std::string FfsFunction::ep_path(int index) const { return dir_ + "/ep" + std::to_string(index); }

Result<void> FfsFunction::start() {
  if (layout_.head_tracker && !ht_) return fail(EINVAL, "ffs: the head-tracker interface needs a HeadTracker");
  if (layout_.control && !control_) return fail(EINVAL, "ffs: the control interface needs a ControlHandler");
  if (layout_.dfu && !dfu_) return fail(EINVAL, "ffs: the DFU interface needs a DfuHandler");
  const std::string p = dir_ + "/ep0";
  ep0_ = ::open(p.c_str(), O_RDWR | O_CLOEXEC);
  if (ep0_ < 0) {
    int e = errno;
    return fail(e, "ffs: cannot open '" + p + "': " + std::strerror(e) + " (is FunctionFS mounted there?)");
  }
  auto r = write_blob(ep0_, ffs_descriptors(layout_), "descriptors", p);
  if (!r && r.error().code == EINVAL && layout_.winusb && layout_.control) {
    // A kernel that refuses the MS OS descriptor: the same function without it (ep0 is still
    // waiting for descriptors after a refused write).
    winusb_refused_ = true;
    layout_.winusb = false;
    r = write_blob(ep0_, ffs_descriptors(layout_), "descriptors", p);
  }
  if (!r) return r;
  if (auto r = write_blob(ep0_, ffs_strings(layout_), "strings", p); !r) return r;
  install_wake_signal();
  stop_ = false;
  ep0_exited_ = ht_exited_ = ctl_exited_ = false;
  ep0_thread_ = std::thread([this] { ep0_main(); });
  if (layout_.head_tracker) ht_thread_ = std::thread([this] { head_tracker_main(); });
  if (layout_.control) ctl_thread_ = std::thread([this] { control_main(); });
  return {};
}

void FfsFunction::stop() {
  stop_ = true;
  cv_.notify_all();
  std::thread* threads[] = {&ep0_thread_, &ht_thread_, &ctl_thread_};
  std::atomic<bool>* exited[] = {&ep0_exited_, &ht_exited_, &ctl_exited_};
  for (int i = 0; i < 3; ++i) {
    if (!threads[i]->joinable()) continue;
    // A thread blocked in an endpoint read/write leaves it with EINTR; re-send until it is out
    // (the signal could land just before it enters the call).
    while (!exited[i]->load()) {
      pthread_kill(threads[i]->native_handle(), SIGUSR2);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    threads[i]->join();
  }
  if (ep0_ >= 0) ::close(ep0_);  // closing ep0 removes the function's descriptors
  ep0_ = -1;
}

FfsFunction::Counters FfsFunction::counters() const {
  Counters c;
  c.ep0_events = ep0_events_;
  c.stalls = stalls_;
  c.head_tracker_reports = reports_;
  c.control_requests = requests_;
  c.io_errors = io_errors_;
  c.responses_dropped = dropped_;
  c.in_halts = in_halts_;
  c.head_tracker_dropped = ht_ ? ht_->dropped() : 0;
  return c;
}

bool FfsFunction::wait_enabled() {
  std::unique_lock lock(mu_);
  cv_.wait_for(lock, std::chrono::milliseconds(100), [this] { return enabled_ || stop_; });
  return !stop_;
}

void FfsFunction::ep0_main() {
  unblock_wake_signal();  // stop()'s SIGUSR2 (the process may block it elsewhere)
  ExitFlag exit{ep0_exited_};
  FdEp0 io(ep0_);
  Ep0Handler h(io, layout_, ht_, dfu_);
  while (!stop_) {
    pollfd p{ep0_, POLLIN, 0};
    int r = ::poll(&p, 1, 100);
    if (dfu_) dfu_->tick(hal::monotonic_ns());
    if (r <= 0) continue;  // timeout or EINTR: look at stop_
    auto res = h.handle_once();
    if (!res) {
      ++io_errors_;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ep0_events_ = h.counters().events;
    stalls_ = h.counters().stalled;
    {
      std::lock_guard lock(mu_);
      enabled_ = h.enabled();
    }
    cv_.notify_all();
  }
}

void FfsFunction::head_tracker_main() {
  ExitFlag exit{ht_exited_};
  EndpointWriter writer;  // its timer signals this thread; unblocks stop()'s SIGUSR2 here (endpoint_write.h)
  int fd = -1;
  while (!stop_) {
    if (!wait_enabled()) break;
    {
      std::lock_guard lock(mu_);
      if (!enabled_) continue;
    }
    if (fd < 0) {
      fd = ::open(ep_path(layout_.ep_index_head_tracker()).c_str(), O_WRONLY | O_CLOEXEC);
      if (fd < 0) {
        ++io_errors_;
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
    }
    hid::HeadTrackerInput rep;
    int64_t wait_ns = 0;
    if (ht_->next_report(hal::monotonic_ns(), rep, wait_ns)) {
      // Waits until the host polls (≤ 1 ms when it does), at most kHeadTrackerReportTimeoutNs.
      const auto o = write_head_tracker_report(writer, fd, rep, stop_);
      if (o.end == EndpointWriter::End::kWritten) {
        ++reports_;
      } else if (o.end == EndpointWriter::End::kTimedOut) {
        ht_->report_dropped();  // Counters::head_tracker_dropped and the sink's `dropped` (facetctl stats)
      } else if (o.end == EndpointWriter::End::kFailed) {
        ++io_errors_;  // ESHUTDOWN: disabled meanwhile; the loop waits for ENABLE again
      }
      continue;
    }
    std::unique_lock lock(mu_);
    cv_.wait_for(lock, std::chrono::nanoseconds(std::min<int64_t>(wait_ns, 100'000'000)), [this] { return stop_.load(); });
  }
  if (fd >= 0) ::close(fd);
}

void FfsFunction::control_main() {
  unblock_wake_signal();  // stop()'s SIGUSR2 (the writer below unblocks it too)
  ExitFlag exit{ctl_exited_};
  int out_fd = -1, in_fd = -1;
  ControlServer server(*control_);
  EndpointWriter writer;  // its timer signals this thread
  if (!writer.bounded())
    event("usb control: no write deadline (timer_create: " + std::string(std::strerror(writer.timer_error())) +
          "): a response the host does not read holds the channel");
  std::vector<uint8_t> buf(16 * 1024);
  while (!stop_) {
    if (!wait_enabled()) break;
    {
      std::lock_guard lock(mu_);
      if (!enabled_) continue;
    }
    if (out_fd < 0) out_fd = ::open(ep_path(layout_.ep_index_control_out()).c_str(), O_RDONLY | O_CLOEXEC);
    // Read-write: a read on it halts it (halt_in_endpoint) after a dropped response.
    if (in_fd < 0) in_fd = ::open(ep_path(layout_.ep_index_control_in()).c_str(), O_RDWR | O_CLOEXEC);
    if (out_fd < 0 || in_fd < 0) {
      ++io_errors_;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    ssize_t n = ::read(out_fd, buf.data(), buf.size());
    if (n < 0) {
      if (errno != EINTR) {
        ++io_errors_;
        server.reset();  // ESHUTDOWN: the host deconfigured; start clean when it returns
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      continue;
    }
    bool host_gone = false;  // a response timed out: the rest of this batch is dropped unsent
    for (const auto& resp : server.feed({buf.data(), size_t(n)}, hal::monotonic_ns())) {
      if (host_gone) {
        drop_response(resp, "an earlier response of its batch was not read");
        continue;
      }
      auto o = writer.write(in_fd, resp, kControlResponseTimeoutNs, stop_);
      // A response that is a multiple of the packet size needs a zero-length packet to end it.
      const bool zlp = o.end == EndpointWriter::End::kWritten && resp.size() % kBulkPacketHs == 0;
      if (zlp) o = writer.write(in_fd, {}, kControlResponseTimeoutNs, stop_);
      if (o.end == EndpointWriter::End::kTimedOut) {
        host_gone = true;
        // Part of it may be at the host (an interrupted endpoint write reports no count,
        // endpoint_write.h): halt IN, so the host's next read is a STALL, not a frame's middle.
        const int halt_error = halt_in_endpoint(in_fd);
        if (halt_error == 0) ++in_halts_;
        drop_response(resp, "the host did not read it in " + std::to_string(kControlResponseTimeoutNs / 1'000'000'000) +
                                " s" + (zlp ? " (its bytes went out, its zero-length end did not)" : "") +
                                (halt_error == 0 ? "; the IN endpoint halted (the host's next read stalls)"
                                                 : "; halting the IN endpoint failed: " + std::string(std::strerror(halt_error))));
      } else if (o.end == EndpointWriter::End::kFailed) {
        ++io_errors_;
      } else if (o.end == EndpointWriter::End::kStopped) {
        break;
      }
    }
    requests_ = server.counters().requests;
  }
  if (out_fd >= 0) ::close(out_fd);
  if (in_fd >= 0) ::close(in_fd);
}

EndpointWriter::Outcome write_head_tracker_report(EndpointWriter& writer, int fd, const hid::HeadTrackerInput& report,
                                                  const std::atomic<bool>& stop, int64_t timeout_ns) {
  return writer.write(fd, report, timeout_ns, stop);
}

void FfsFunction::drop_response(std::span<const uint8_t> resp, const std::string& why) {
  const uint64_t total = ++dropped_;
  const uint8_t op = resp.size() > 3 ? uint8_t(resp[3] & ~kResponseBit) : 0;
  const unsigned seq = resp.size() > 5 ? unsigned(resp[4] | resp[5] << 8) : 0;
  event("usb control: the response to " + std::string(op_name(op)) + " (sequence " + std::to_string(seq) + ", " +
        std::to_string(resp.size()) + " bytes) dropped: " + why + "; " + std::to_string(total) + " dropped since start");
}

void FfsFunction::event(const std::string& line) {
  if (on_event_) on_event_(line);
}

}  // namespace facet::output::usb
