cmake_minimum_required(VERSION 3.25)
project(facet VERSION 0.1.0 LANGUAGES C CXX)

# Layout (DESIGN §1): hal <- tracker <- output <- firmware; tests depend on all.
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

option(FACET_SANITIZE "Build with AddressSanitizer and UBSan" OFF)
option(FACET_TRACKER_ONLY "Build only hal + tracker and their tests (cross builds)" OFF)
option(FACET_NATIVE "Tune for the build machine (-march=native); off for portable binaries" OFF)
option(FACET_FUZZ "Build only the libFuzzer targets (clang; preset fuzz, tests/fuzz)" OFF)
option(FACET_FIRMWARE_ONLY "Build the firmware and its tools, no tests or evaluation tools (the arm64 board's cross build, cmake/aarch64-sysroot.cmake)" OFF)

add_compile_options(-Wall -Wextra -Werror)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
   AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12's false positives located in libstdc++, the AVX-512 intrinsics and Eigen, silenced for
  # the text of those headers only (the header says which and why). They appear at -O3: Release
  # (the release and aarch64 presets); the -O2 and -O0 builds do without.
  add_compile_options("$<$<AND:$<COMPILE_LANGUAGE:CXX>,$<CONFIG:Release>>:SHELL:-include ${CMAKE_SOURCE_DIR}/cmake/gcc12_header_warnings.h>")
endif()
# Executables and modules keep their debug info zlib-compressed (about 4x smaller; gdb, valgrind and
# ASan's symboliser read it): uncompressed, a fresh build and the sanitizer build took ~9 GB, and
# session 17's CI run ran out of disk while linking.
add_link_options(LINKER:--compress-debug-sections=zlib)
if(FACET_NATIVE)
  add_compile_options(-march=native)
endif()
if(FACET_SANITIZE)
  # -O1: what ASan recommends; -O0 (Debug alone) makes the instrumented suites needlessly slow.
  add_compile_options(-O1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Where the shared data sets live unless $FACET_DATA says otherwise (DESIGN §8).
set(FACET_DEFAULT_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Default data folder")
get_filename_component(FACET_DEFAULT_DATA_DIR "${FACET_DEFAULT_DATA_DIR}" ABSOLUTE)

if(CMAKE_CROSSCOMPILING AND NOT FACET_FIRMWARE_ONLY)
  # aarch64 preset: the fixed-point core only (cmake/cross_core.cmake).
  find_package(Threads REQUIRED)
  include(cmake/version.cmake)
  include(cmake/cross_core.cmake)
  return()
endif()

find_package(PkgConfig REQUIRED)
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio objdetect)

include(cmake/version.cmake)
include(GNUInstallDirs)

# The build tree mirrors the install tree's share/facet (models, board profiles) with links into
# the source tree, so that binaries in build/bin and build/tests find them as installed ones do
# (hal/data.h share_dir()).
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/share/facet)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/tracker/models ${CMAKE_BINARY_DIR}/share/facet/models SYMBOLIC)
file(CREATE_LINK ${CMAKE_SOURCE_DIR}/board ${CMAKE_BINARY_DIR}/share/facet/boards SYMBOLIC)

if(FACET_FUZZ)
  # libFuzzer binaries only: hal and the parsers the targets need, instrumented (tests/fuzz).
  find_package(nlohmann_json 3.10 REQUIRED)
  # -Wno-error: clang's warnings on the whole tree are not this build's business.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -Wno-error)
  add_link_options(-fsanitize=address,undefined)
  add_subdirectory(hal)
  add_subdirectory(tracker)
  add_subdirectory(tests/fuzz)
  return()
endif()

enable_testing()

add_subdirectory(hal)
add_subdirectory(tracker)
if(NOT FACET_TRACKER_ONLY)
  add_subdirectory(output)
  add_subdirectory(firmware)
  add_subdirectory(board/qemu)
endif()
if(NOT FACET_FIRMWARE_ONLY)
  add_subdirectory(tests)
endif()
