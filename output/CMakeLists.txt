# output: the sinks that publish TrackResults (DESIGN §1, §4, §5, §6).
#   src/   registry, option parsing, pose conversions shared by every protocol
#   file/  JSON Lines + overlay video          hid/  report encoders, descriptors, /dev/hidgN writer
#   net/   vmc (OSC), osf, ifm, opentrack over UDP
find_package(nlohmann_json 3.10 REQUIRED)

add_library(facet_output
  src/registry.cpp
  src/options.cpp
  src/pose.cpp
  src/builtin.cpp
  file/file_sink.cpp
  hid/hid_reports.cpp
  hid/hid_descriptors.cpp
  hid/hid_writer.cpp
  hid/hid_sink.cpp
  net/udp.cpp
  net/osc.cpp
  net/net_sink.cpp
  net/vmc_sink.cpp
  net/osf_sink.cpp
  net/ifm_sink.cpp
  net/opentrack_sink.cpp
)
target_compile_definitions(facet_output PRIVATE FACET_HAS_NET_SINKS=1 FACET_HAS_FILE_SINK=1)
target_include_directories(facet_output PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                        PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_output
  PUBLIC facet_tracker nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_videoio opencv_calib3d)

# The avatar renderer (display sink) plugs in here from its own folder, owned by the display work:
# its CMakeLists adds its sources with target_sources(facet_output PRIVATE ...) and
# target_compile_definitions(facet_output PRIVATE FACET_HAS_DISPLAY_SINK=1), and defines
# facet::output::make_display_sink (declared in src/factories.h), which register_builtin_sinks()
# then registers as "display".
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/display/CMakeLists.txt)
  add_subdirectory(display)
endif()
