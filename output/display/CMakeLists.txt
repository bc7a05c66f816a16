# output/display: the avatar renderer (GLES 2) and its offscreen / kms backends (DESIGN §6).
pkg_check_modules(FACET_GL REQUIRED IMPORTED_TARGET egl glesv2)
pkg_check_modules(FACET_KMS REQUIRED IMPORTED_TARGET gbm libdrm)

add_library(facet_display
  src/avatar_mesh.cpp
  src/egl_util.cpp
  src/offscreen_backend.cpp
  src/renderer.cpp
  src/kms_select.cpp
  src/kms_backend.cpp
)
target_include_directories(facet_display PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_display PUBLIC facet_output facet_tracker facet_hal
                                    PRIVATE PkgConfig::FACET_GL PkgConfig::FACET_KMS)
