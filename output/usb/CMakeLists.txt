# usb: the composite gadget in configfs, FunctionFS (head-tracker HID, vendor control), NCM's
# DHCP responder, the UVC webcam (DESIGN §4, §4.1).
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
add_library(facet_usb
  gadget.cpp
  ffs.cpp
  control.cpp
  ffs_function.cpp
  endpoint_write.cpp
  dhcp.cpp
  head_tracker_sink.cpp
  uvc/control.cpp
  uvc/function.cpp
  uvc/encoder.cpp
  uvc/streamer.cpp
  uvc/sink.cpp
  dfu.cpp
)
target_link_libraries(facet_usb PUBLIC facet_output facet_hal
  PRIVATE opencv_core opencv_imgproc PkgConfig::TURBOJPEG)
