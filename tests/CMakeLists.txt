# One suite per module (DESIGN §8). Labels: unit, data, gl, usb, reliability, qemu, slow.
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(facet_test_support STATIC common/test_data.cpp)
target_include_directories(facet_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(facet_test_support PUBLIC facet_hal GTest::gtest)

# facet_add_test(NAME SOURCES... LIBS ... LABELS ... [ENVIRONMENT VAR=value...]): one gtest binary,
# each TEST a ctest case (ENVIRONMENT: e.g. ASAN_OPTIONS=detect_leaks=0 for Mesa's GL tests).
function(facet_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS;ENVIRONMENT" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE facet_test_support GTest::gtest_main ${T_LIBS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  string(REPLACE ";" "\\;" labels "${T_LABELS}")
  string(REPLACE ";" "\\;" environment "${T_ENVIRONMENT}")
  gtest_discover_tests(${name} PROPERTIES LABELS "${labels}" ENVIRONMENT "${environment}"
                       DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(hal)
add_subdirectory(tracker)
if(NOT FACET_TRACKER_ONLY)
  add_subdirectory(output)
  add_subdirectory(firmware)
endif()
