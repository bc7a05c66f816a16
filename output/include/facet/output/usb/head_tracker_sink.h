#pragma once
// The sink that feeds the USB head tracker (usb/ffs.h HeadTracker): per tracked result, input
// report 3 (hid::HeadTrackerEncoder, with the sink's own pose conversion and recenter) is offered
// to the HeadTracker, which decides whether and when it goes out (reporting and power on, at the
// requested period). facetd adds it when usb.head_tracker is on; it has no config entry.
// Ownership: borrows `target` (must outlive the sink). Counters: published = reports offered;
// dropped = reports the host did not poll within kHeadTrackerReportTimeoutNs (HeadTracker::dropped,
// what facetctl stats shows as the usb_head_tracker sink's `dropped`).
// Thread safety: like every sink, one call at a time (HeadTracker locks internally).

#include <memory>

#include "facet/output/sink.h"
#include "facet/output/usb/ffs.h"

namespace facet::output::usb {

std::unique_ptr<Sink> make_head_tracker_sink(HeadTracker& target, bool mirror = false);

}  // namespace facet::output::usb
