# hal: Frame, Error/expected, clocks, the Camera interface and its backends (DESIGN §1, §2).
find_package(nlohmann_json 3.10 REQUIRED)
pkg_check_modules(TURBOJPEG REQUIRED IMPORTED_TARGET libturbojpeg)
pkg_check_modules(LIBCAMERA REQUIRED IMPORTED_TARGET libcamera)

add_library(facet_hal
  src/error.cpp
  src/clock.cpp
  src/data.cpp
  src/json_fields.cpp
  src/uri.cpp
  src/camera.cpp
  src/convert.cpp
  src/replay_camera.cpp
  src/y4m_reader.cpp
  src/v4l2_camera.cpp
  src/libcamera_camera.cpp
)
target_include_directories(facet_hal
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_BINARY_DIR}/generated
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_hal PUBLIC Threads::Threads nlohmann_json::nlohmann_json
  PRIVATE opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio PkgConfig::TURBOJPEG PkgConfig::LIBCAMERA)

add_executable(facet-hal-probe tools/facet_hal_probe.cpp)
target_link_libraries(facet-hal-probe PRIVATE facet_hal)
install(TARGETS facet-hal-probe RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
