#pragma once
// FfsFunction: facet's FunctionFS function at run time, on a mounted FunctionFS instance
// (Gadget::mount_ffs). start() opens DIR/ep0 and writes the descriptor and string blobs (after
// which the kernel creates ep1…; the UDC may be bound only then), and runs:
//   ep0 thread          Ep0Handler over ep0 (events, head-tracker class requests, stalls)
//   head-tracker thread writes input report 3 to its interrupt endpoint when HeadTracker says one
//                       is due (reporting and power on, at the requested period)
//   control thread      reads the bulk OUT endpoint into ControlServer and writes its responses
//                       to bulk IN, each within kControlResponseTimeoutNs (EndpointWriter)
// FunctionFS endpoint I/O blocks until the host transfers (FunctionFS has no poll() on endpoint
// files), so these threads never touch the tracker's path; stop() wakes them with SIGUSR2 (a
// no-op handler installed without SA_RESTART) and joins them; each of them unblocks SIGUSR2 for
// itself first (unblock_wake_signal, endpoint_write.h), so the process may block it everywhere
// else. Call Gadget::unbind() before stop() on shutdown: DISABLE ends any transfer in flight.
//
// Ownership: borrows the HeadTracker and the ControlHandler (both must outlive stop()); owns the
// fds and threads. Thread safety: start()/stop() from one thread; the head-tracker sink only
// touches HeadTracker (which locks).
//
// A response the host does not read (its program died between request and response) would hold
// the control thread in its write, and no later request would be read. Each response write is
// therefore bounded: at kControlResponseTimeoutNs after it began, the kernel dequeues it (see
// endpoint_write.h), the response is dropped (never sent later; the rest of its batch too),
// counted (Counters::responses_dropped) and reported through the event log naming its opcode and
// sequence; the IN endpoint is then halted (halt_in_endpoint, endpoint_write.h): part of the
// response may have reached the host (the kernel's dequeue keeps no count for us), so the host's
// next IN transfer gets a STALL instead of a frame that continues nothing, and knows that whatever
// frame it had begun is over (facetctl clears the halt and reads on, resynchronised on the next
// frame's magic). Then the channel reads the next request. A host that retries the same request (same
// sequence, opcode and payload) gets the response again from ControlServer's cache only when it was
// the last request answered without an error; any other (an error's, or an earlier one of the
// dropped batch) runs again.

#include <atomic>
#include <condition_variable>
#include <functional>
#include <span>
#include <mutex>
#include <string>
#include <thread>

#include "facet/hal/error.h"
#include "facet/output/usb/control.h"
#include "facet/output/usb/endpoint_write.h"
#include "facet/output/usb/ffs.h"

namespace facet::output::usb {

// How long a control response may wait for the host to read it (a live host reads within
// milliseconds: its IN transfer is already pending when the response is written).
inline constexpr int64_t kControlResponseTimeoutNs = 3'000'000'000;

// How long a head-tracker input report may wait for the host to poll the interrupt IN endpoint:
// the control responses' bound. A host that stopped polling (its program gone, the interface still
// enabled) holds the head-tracker thread that long at most; the report is then dropped
// (Counters::head_tracker_dropped) and the next one written is the newest pose (HeadTracker keeps
// only the latest), never a pose that waited.
inline constexpr int64_t kHeadTrackerReportTimeoutNs = kControlResponseTimeoutNs;

// The head-tracker thread's write of one report to the interrupt IN endpoint file `fd`, bounded
// by `timeout_ns` (EndpointWriter: `writer` belongs to the calling thread).
EndpointWriter::Outcome write_head_tracker_report(EndpointWriter& writer, int fd, const hid::HeadTrackerInput& report,
                                                  const std::atomic<bool>& stop,
                                                  int64_t timeout_ns = kHeadTrackerReportTimeoutNs);

class FfsFunction {
 public:
  struct Counters {
    uint64_t ep0_events = 0, stalls = 0, head_tracker_reports = 0, control_requests = 0, io_errors = 0;
    uint64_t responses_dropped = 0;  // control responses the host did not read in time
    uint64_t in_halts = 0;           // times the control IN endpoint was halted after such a drop
    uint64_t head_tracker_dropped = 0;  // head-tracker reports the host did not poll in time (HeadTracker::dropped)
  };
  // One line per event worth a log line (a dropped response); called on the control thread.
  using EventLog = std::function<void(const std::string&)>;

  // `dfu` serves the DFU interface when layout.dfu (borrowed; must outlive stop()).
  FfsFunction(std::string mount_dir, FfsLayout layout, HeadTracker* head_tracker, ControlHandler* control,
              DfuHandler* dfu = nullptr);
  ~FfsFunction();  // stop()
  FfsFunction(const FfsFunction&) = delete;
  FfsFunction& operator=(const FfsFunction&) = delete;

  // Opens ep0, writes the blobs (EINVAL from the kernel names the blob), starts the ep0 thread;
  // the endpoint threads start once ENABLE arrives. Errors name the file.
  Result<void> start();
  // Before start(): where events go (default: nowhere).
  void set_event_log(EventLog log) { on_event_ = std::move(log); }
  void stop();
  Counters counters() const;
  // True when the kernel refused the MS OS (WINUSB) descriptor and the function runs without it.
  bool winusb_refused() const { return winusb_refused_; }

 private:
  void ep0_main();
  void head_tracker_main();
  void control_main();
  bool wait_enabled();  // false when stopping
  void drop_response(std::span<const uint8_t> resp, const std::string& why);
  void event(const std::string& line);
  std::string ep_path(int index) const;

  std::string dir_;
  FfsLayout layout_;
  HeadTracker* ht_;
  ControlHandler* control_;
  DfuHandler* dfu_;
  int ep0_ = -1;
  bool winusb_refused_ = false;
  std::atomic<bool> stop_{false};
  std::atomic<bool> ep0_exited_{false}, ht_exited_{false}, ctl_exited_{false};
  std::mutex mu_;
  std::condition_variable cv_;
  bool enabled_ = false;
  std::thread ep0_thread_, ht_thread_, ctl_thread_;
  std::atomic<uint64_t> ep0_events_{0}, stalls_{0}, reports_{0}, requests_{0}, io_errors_{0}, dropped_{0};
  std::atomic<uint64_t> in_halts_{0};
  EventLog on_event_;
};

}  // namespace facet::output::usb
