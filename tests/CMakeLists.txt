# One suite per module (DESIGN §8). Labels: unit, data, gl, usb, reliability, qemu, slow.
if(NOT TARGET GTest::gtest)  # cross builds build it from source (cmake/cross_core.cmake)
  find_package(GTest REQUIRED)
endif()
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
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_LIST ${name}_TESTS)
  # gtest_discover_tests' PROPERTIES flattens list values (LABELS "unit;data" arrived as "unit"
  # only), so the list-valued properties are set by a ctest include file that runs after
  # discovery's own, as bracket arguments (kept whole, nothing in them evaluated).
  set(props "LABELS [==[${T_LABELS}]==]")
  if(T_ENVIRONMENT)
    string(APPEND props " ENVIRONMENT [==[${T_ENVIRONMENT}]==]")
  endif()
  set(props_file ${CMAKE_CURRENT_BINARY_DIR}/${name}_properties.cmake)
  file(WRITE ${props_file}
       "if(${name}_TESTS)\n  set_tests_properties(\${${name}_TESTS} PROPERTIES ${props})\nendif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${props_file})
endfunction()

if(FACET_REGRESSOR_ONLY)
  add_subdirectory(tracker)
  return()
endif()
add_subdirectory(hal)
add_subdirectory(tracker)
if(NOT FACET_TRACKER_ONLY)
  add_subdirectory(output)
  add_subdirectory(firmware)
  add_subdirectory(fuzz)
  # The installed firmware finds its own models and tracks the sample clip (cmake --install into a
  # temporary prefix; README "Installing").
  add_test(NAME install.TracksTheClipFromAPrefix
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/install_tracks_clip.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR}
                   ${CMAKE_BINARY_DIR}/samples/franck.mp4)
  set_tests_properties(install.TracksTheClipFromAPrefix PROPERTIES LABELS "unit" SKIP_RETURN_CODE 77)
endif()
