# host/: programs that run on the PC the device is plugged into.
#   facetctl/  control channel (libusb), report-1 stream and bridge (hidapi, output/net sinks)
find_package(PkgConfig REQUIRED)
pkg_check_modules(FACET_LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
pkg_check_modules(FACET_HIDAPI REQUIRED IMPORTED_TARGET hidapi-hidraw)
find_package(CLI11 REQUIRED)

# What the tests use without a device: report decoding and the bridge.
add_library(facet_facetctl_core STATIC facetctl/report_decode.cpp facetctl/bridge.cpp facetctl/udev_rule.cpp
                                       facetctl/calibrate_client.cpp)
target_include_directories(facet_facetctl_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/facetctl)
target_link_libraries(facet_facetctl_core PUBLIC facet_output facet_usb PkgConfig::FACET_LIBUSB)

add_executable(facetctl facetctl/main.cpp facetctl/device.cpp)
target_link_libraries(facetctl PRIVATE facet_facetctl_core PkgConfig::FACET_LIBUSB PkgConfig::FACET_HIDAPI CLI11::CLI11)
