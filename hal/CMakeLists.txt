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
  src/module.cpp
)
target_include_directories(facet_hal
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_BINARY_DIR}/generated
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_hal PUBLIC Threads::Threads nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS}
  PRIVATE opencv_core opencv_imgproc PkgConfig::TURBOJPEG PkgConfig::LIBCAMERA)
# Loadable modules (facet/hal/module.h) go to bin/<FACET_MODULE_RELDIR> in the build tree and to
# the same place relative to the installed bin/, so an executable finds them beside itself.
file(RELATIVE_PATH FACET_MODULE_RELDIR "/${CMAKE_INSTALL_BINDIR}" "/${CMAKE_INSTALL_LIBDIR}/facet")
set(FACET_MODULE_RELDIR ${FACET_MODULE_RELDIR} CACHE INTERNAL "module folder relative to bin/")
set(FACET_MODULE_OUTPUT_DIR ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/${FACET_MODULE_RELDIR} CACHE INTERNAL "")
target_compile_definitions(facet_hal PRIVATE FACET_MODULE_RELDIR="${FACET_MODULE_RELDIR}")

# facet_hal_media: the replay camera's video-file and image-folder sources (OpenCV videoio and
# imgcodecs), loaded only when such a source is opened (src/replay_source.h).
add_library(facet_hal_media MODULE src/media/replay_media.cpp)
target_include_directories(facet_hal_media PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(facet_hal_media PRIVATE opencv_core opencv_imgcodecs opencv_videoio)
set_target_properties(facet_hal_media PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${FACET_MODULE_OUTPUT_DIR}
                                                 CXX_VISIBILITY_PRESET hidden)
add_dependencies(facet_hal facet_hal_media)  # whatever links hal can replay videos
install(TARGETS facet_hal_media LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/facet COMPONENT runtime)

add_executable(facet-hal-probe tools/facet_hal_probe.cpp)
target_link_libraries(facet-hal-probe PRIVATE facet_hal)
install(TARGETS facet-hal-probe RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
