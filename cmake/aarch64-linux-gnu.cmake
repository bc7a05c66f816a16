# Cross toolchain for aarch64 (Debian bookworm crossbuild-essential-arm64), tests run under
# qemu-aarch64-static (qemu-user-static; no binfmt needed): ctest and gtest_discover_tests call the
# emulator with -L so the target's dynamic loader and libraries come from the cross sysroot.
#   cmake --preset aarch64 && cmake --build build-aarch64 -j2 && ctest --test-dir build-aarch64
# With a cross compiler the top-level CMakeLists.txt builds only the fixed-point core
# (cmake/cross_core.cmake): the target has no OpenCV, Eigen or libcamera here.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(FACET_CROSS_SYSROOT /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH ${FACET_CROSS_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
find_program(FACET_QEMU_AARCH64 qemu-aarch64-static REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR ${FACET_QEMU_AARCH64};-L;${FACET_CROSS_SYSROOT})
