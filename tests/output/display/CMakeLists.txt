# Display suites: blending and mesh checks (unit), renderer and golden images (gl), KMS selection.
add_library(facet_display_test_mesh STATIC test_mesh.cpp)
target_link_libraries(facet_display_test_mesh PUBLIC facet_display)

facet_add_test(display_mesh_test SOURCES test_avatar_mesh.cpp
  LIBS facet_display facet_display_test_mesh LABELS unit)

# Mesa's llvmpipe leaks at unload: GL suites run without LeakSanitizer.
facet_add_test(display_render_test SOURCES test_renderer.cpp
  LIBS facet_display facet_display_test_mesh opencv_core opencv_imgcodecs LABELS gl
  ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)

facet_add_test(display_kms_select_test SOURCES test_kms_select.cpp LIBS facet_display LABELS unit)
target_compile_definitions(display_kms_select_test PRIVATE
  FACET_DISPLAY_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
facet_add_test(display_kms_backend_test SOURCES test_kms_backend.cpp LIBS facet_display LABELS gl
  ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)

# The ICT head from the shipped tracker/models/face.fmodel.
facet_add_test(display_face_avatar_test SOURCES test_face_avatar.cpp LIBS facet_display LABELS unit)
facet_add_test(display_mesh_lod_test SOURCES test_display_mesh.cpp LIBS facet_display LABELS unit)
facet_add_test(display_golden_test SOURCES test_golden.cpp
  LIBS facet_display opencv_core opencv_imgcodecs LABELS gl
  ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)
target_compile_definitions(display_golden_test PRIVATE
  FACET_DISPLAY_GOLDEN="${CMAKE_CURRENT_SOURCE_DIR}/golden")
facet_add_test(display_sink_test SOURCES test_display_sink.cpp
  LIBS facet_output facet_display opencv_core opencv_imgcodecs opencv_videoio LABELS gl
  ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)

# The prompt overlay: its glyphs compared with FreeType's own rendering (so the test links it too).
pkg_check_modules(FACET_FREETYPE_TEST REQUIRED IMPORTED_TARGET freetype2)
facet_add_test(display_prompt_overlay_test SOURCES test_prompt_overlay.cpp
  LIBS facet_output facet_display facet_display_test_mesh PkgConfig::FACET_FREETYPE_TEST opencv_core opencv_imgproc
       opencv_imgcodecs LABELS gl
  ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)
