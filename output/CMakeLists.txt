# output: the sinks that publish TrackResults (DESIGN §1, §4, §5, §6).
#   src/   registry, option parsing, pose conversions shared by every protocol
#   file/  JSON Lines + overlay video          hid/  report encoders, descriptors, /dev/hidgN writer
#   net/   vmc (OSC), osf, ifm, opentrack over UDP
find_package(nlohmann_json 3.10 REQUIRED)
pkg_check_modules(LIBAV REQUIRED IMPORTED_TARGET libavformat libavcodec libswscale libavutil)

# The checked video writer (file sink overlay, display sink avatar) and PNG writer: a front end
# here, the code on Debian's FFmpeg libraries and OpenCV imgcodecs in the loadable module
# facet_output_media, loaded at the first video or PNG (file/media_module.h).
add_library(facet_video STATIC file/video_writer.cpp)
target_include_directories(facet_video PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(facet_video PUBLIC facet_hal)
add_library(facet_output_media MODULE file/av_video_encoder.cpp)
target_include_directories(facet_output_media PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                      ${PROJECT_SOURCE_DIR}/hal/include)
target_link_libraries(facet_output_media PRIVATE PkgConfig::LIBAV opencv_core opencv_imgcodecs)
set_target_properties(facet_output_media PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${FACET_MODULE_OUTPUT_DIR}
                                                    CXX_VISIBILITY_PRESET hidden)
add_dependencies(facet_video facet_output_media)
install(TARGETS facet_output_media LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/facet COMPONENT runtime)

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
target_include_directories(facet_output PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                        PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_output
  PUBLIC facet_tracker facet_video nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_calib3d)

# The avatar renderer (display/): its own library, plus the "display" sink's source, which joins
# facet_output (registered by register_builtin_sinks()).
add_subdirectory(display)

add_subdirectory(usb)
add_subdirectory(host)
