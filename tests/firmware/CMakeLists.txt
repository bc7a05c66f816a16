# Firmware suites (facetd loop, config, update engine).
facet_add_test(firmware_config_test SOURCES test_config.cpp test_config_store.cpp test_board.cpp test_user_file.cpp
               LIBS facet_firmware LABELS "unit;reliability")
facet_add_test(firmware_loop_test SOURCES test_loop.cpp test_controls.cpp
               LIBS facet_firmware LABELS "unit;reliability")
facet_add_test(firmware_robustness_test SOURCES test_loop_robustness.cpp test_config_robustness.cpp
               LIBS facet_firmware LABELS "unit;reliability")
facet_add_test(firmware_facetd_test SOURCES test_facetd_process.cpp LIBS facet_firmware opencv_core opencv_videoio
               LABELS "unit;reliability")
target_compile_definitions(firmware_facetd_test PRIVATE FACET_FACETD_PATH="$<TARGET_FILE:facetd>")
# The receivers' decoders (tests/output/receiver_decoders.h, OSC through liblo) on facetd's output.
pkg_check_modules(FACET_FIRMWARE_LIBLO REQUIRED IMPORTED_TARGET liblo)
target_include_directories(firmware_facetd_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/output)
target_link_libraries(firmware_facetd_test PRIVATE PkgConfig::FACET_FIRMWARE_LIBLO facet_output)
add_dependencies(firmware_facetd_test facetd)
# facetd's own main linked with the FakeTracker (tests only): the signal/shutdown path is tested on a
# real process whether or not this tree has the real Tracker yet.
add_executable(facetd-with-fake-tracker ${CMAKE_SOURCE_DIR}/firmware/facetd/main.cpp fake_tracker_factory.cpp)
target_link_libraries(facetd-with-fake-tracker PRIVATE facet_facetd_calibrate facet_facetd_wiring)
set_target_properties(facetd-with-fake-tracker PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
target_compile_definitions(firmware_facetd_test PRIVATE FACET_FAKE_FACETD_PATH="$<TARGET_FILE:facetd-with-fake-tracker>")
add_dependencies(firmware_facetd_test facetd-with-fake-tracker)
facet_add_test(firmware_usb_test SOURCES test_usb_control.cpp test_usb_calibrate.cpp
               LIBS facet_facetd_wiring facet_facetd_calibrate facet_facetd_tracker facet_facetctl_core LABELS "usb;unit")
target_compile_definitions(firmware_usb_test PRIVATE FACET_GADGET_PATH="$<TARGET_FILE:facet-gadget>")
add_dependencies(firmware_usb_test facet-gadget)

# Bounded soak (board/host/soak.py): facetd on the replay camera for 150 s with the camera
# vanishing and stalling and the file sink stalling; RSS, fds and threads must stay flat.
find_package(Python3 COMPONENTS Interpreter REQUIRED)
set(soak_clip "")
if(EXISTS ${FACET_DEFAULT_DATA_DIR}/video/franck.mp4)
  set(soak_clip --clip ${FACET_DEFAULT_DATA_DIR}/video/franck.mp4)
endif()
add_test(NAME soak_bounded
         COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/board/host/soak.py --seconds 150 --warmup-s 30
                 --vanish-after 150 --facetd $<TARGET_FILE:facetd> ${soak_clip} --check --quiet)
set_tests_properties(soak_bounded PROPERTIES LABELS "reliability" TIMEOUT 400)

# The update engine: image, boot state, install refusals, selection, health, the bounded power-cut run.
facet_add_test(firmware_update_test SOURCES test_update.cpp LIBS facet_update LABELS "unit;reliability")

# The per-user mode in facetd's run: no user selected = the generic Tracker's results exactly.
facet_add_test(firmware_user_run_test SOURCES test_user_run.cpp LIBS facet_facetd_calibrate facet_facetd_tracker
               LABELS "unit;data")

# The calibration's HDMI screen: the hooks' order in a real (short, refused) calibration over a
# replay, the overlay's text per state, the frames rendered offscreen.
facet_add_test(firmware_calibrate_screen_test SOURCES test_calibrate_screen.cpp
               LIBS facet_facetd_calibrate facet_facetd_tracker opencv_core opencv_imgcodecs LABELS "gl;data"
               ENVIRONMENT ASAN_OPTIONS=detect_leaks=0)
