# usb: the composite gadget in configfs, FunctionFS (head-tracker HID, vendor control), NCM's
# DHCP responder (DESIGN §4, §4.1).
add_library(facet_usb
  gadget.cpp
  ffs.cpp
  control.cpp
  ffs_function.cpp
  dhcp.cpp
  head_tracker_sink.cpp
)
target_link_libraries(facet_usb PUBLIC facet_output facet_hal)
