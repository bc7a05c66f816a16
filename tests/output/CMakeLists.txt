# Output sink suites (file, hid, net, usb, display).
set(FACET_GOLDEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/golden)
add_executable(output_make_golden make_golden.cpp)
target_link_libraries(output_make_golden PRIVATE facet_output)
set_target_properties(output_make_golden PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

facet_add_test(output_pose_test SOURCES test_pose.cpp LIBS facet_output LABELS unit)
facet_add_test(output_registry_test SOURCES test_registry.cpp LIBS facet_output LABELS unit)
facet_add_test(output_hid_test SOURCES test_hid.cpp hid_descriptor_walker.cpp LIBS facet_output LABELS unit)

facet_add_test(output_file_test SOURCES test_file.cpp LIBS facet_output opencv_core opencv_videoio LABELS unit)
pkg_check_modules(FACET_LIBLO REQUIRED IMPORTED_TARGET liblo)
facet_add_test(output_net_test SOURCES test_net.cpp LIBS facet_output PkgConfig::FACET_LIBLO LABELS unit)
target_compile_definitions(output_hid_test PRIVATE FACET_GOLDEN_DIR="${FACET_GOLDEN_DIR}")
target_compile_definitions(output_net_test PRIVATE FACET_GOLDEN_DIR="${FACET_GOLDEN_DIR}")

add_subdirectory(display)

# Independent Python decoders of the golden packets (struct, from the documented layouts).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME output_golden_python
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/parse_golden.py ${FACET_GOLDEN_DIR})
set_tests_properties(output_golden_python PROPERTIES LABELS unit)

# The file sink against a full disk and restarts.
facet_add_test(output_file_robustness_test SOURCES test_file_robustness.cpp LIBS facet_output
               LABELS "unit;reliability")

add_subdirectory(usb)
