#pragma once
// StreamingInstall: what the USB transports (DFU, usb/dfu.h; the control channel's update
// requests, usb/control.h) feed an update image into. The update engine (firmware/update)
// implements it; output/ knows only this interface (DESIGN §1: output must not depend on firmware).
//
// A session: begin() → write() the image's bytes in order, in any chunking → finish() (all bytes
// were sent: verify, read back, switch slots) or abort(). A failed call ends the session; the next
// begin() starts a new one. Error codes (Error::code) say what went wrong, and the transports map
// them (dfu_status_for_error, usb/dfu.h):
//   ENOEXEC, EMEDIUMTYPE, E2BIG   not a facet image, for another board, bytes past its end
//   EKEYREJECTED, EPERM, EBADMSG  signature, downgrade, a chunk's hash
//   EFBIG                         larger than the slot
//   ENODATA                       finish() before the whole image arrived
//   EILSEQ                        the slot's read-back does not match
//   EBUSY                         no install now (the running slot is on trial, or another session)
//   others (EIO, ENOSPC, …)       the slot could not be written
// Thread safety: implementations lock; a transport calls from its own thread.

#include <cstdint>
#include <span>
#include <string>

#include "facet/hal/error.h"

namespace facet::output::usb {

class StreamingInstall {
 public:
  virtual ~StreamingInstall() = default;
  // `declared_size`: the image's size when the transport knows it (0 = unknown, as with DFU); a
  // mismatch with the image's header is refused before anything is written.
  virtual Result<void> begin(uint64_t declared_size) = 0;
  virtual Result<void> write(std::span<const uint8_t> bytes) = 0;
  // On success: a one-line description of what was installed (slot, version) for logs and replies.
  virtual Result<std::string> finish() = 0;
  virtual void abort() = 0;
};

}  // namespace facet::output::usb
