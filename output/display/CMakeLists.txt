# output/display: the avatar renderer (GLES 2) and its offscreen / kms backends (DESIGN §6).
find_package(nlohmann_json 3.10 REQUIRED)
pkg_check_modules(FACET_GL REQUIRED IMPORTED_TARGET egl glesv2)
pkg_check_modules(FACET_KMS REQUIRED IMPORTED_TARGET gbm libdrm)
# The prompt overlay's glyphs (prompt_overlay.h): Debian's libfreetype-dev.
pkg_check_modules(FACET_FREETYPE REQUIRED IMPORTED_TARGET freetype2)

add_library(facet_display
  src/avatar_display.cpp
  src/avatar_mesh.cpp
  src/display_mesh.cpp
  src/egl_util.cpp
  src/gl_program.cpp
  src/prompt_overlay.cpp
  src/offscreen_backend.cpp
  src/renderer.cpp
  src/kms_select.cpp
  src/kms_backend.cpp
)
target_include_directories(facet_display PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_display PUBLIC facet_tracker facet_hal
  PRIVATE PkgConfig::FACET_GL PkgConfig::FACET_KMS PkgConfig::FACET_FREETYPE nlohmann_json::nlohmann_json facet_video
          opencv_core)
target_sources(facet_display PRIVATE src/face_model_avatar.cpp)

add_executable(facet-avatar tools/facet_avatar.cpp)
target_link_libraries(facet-avatar PRIVATE facet_display facet_video nlohmann_json::nlohmann_json
                                           opencv_core)
install(TARGETS facet-avatar RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

# The "display" sink joins facet_output (registered by register_builtin_sinks()).
target_sources(facet_output PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src/display_sink.cpp)
target_link_libraries(facet_output PRIVATE facet_display)
