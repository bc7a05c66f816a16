# Cross builds (cmake/aarch64-linux-gnu.cmake): the landmark cascade core and the suites that
# need nothing else, built from the same sources as the host build. hal contributes only its
# header-level pieces (Error, clocks, data folder); googletest is built from Debian's sources in
# /usr/src/googletest (libgtest-dev), since no arm64 libraries are installed.
enable_testing()
set(FACET_REGRESSOR_ONLY ON)
add_library(facet_hal STATIC hal/src/error.cpp hal/src/clock.cpp hal/src/data.cpp)
# GCC 12 -O3 false positive on std::string's inlined replace (GCC bug 105329) in errno_name().
set_source_files_properties(hal/src/error.cpp PROPERTIES COMPILE_OPTIONS -Wno-restrict)
target_include_directories(facet_hal PUBLIC ${CMAKE_SOURCE_DIR}/hal/include ${CMAKE_BINARY_DIR}/generated)
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
add_subdirectory(/usr/src/googletest ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
target_compile_options(gtest PRIVATE -Wno-error)
if(NOT TARGET GTest::gtest)  # googletest >= 1.11 defines these itself
  add_library(GTest::gtest ALIAS gtest)
  add_library(GTest::gtest_main ALIAS gtest_main)
endif()
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/share/facet)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/tracker/models ${CMAKE_BINARY_DIR}/share/facet/models SYMBOLIC)
add_subdirectory(tracker)
add_subdirectory(tests)
