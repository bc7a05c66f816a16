# Cross build of facet's firmware and tools for aarch64 against an unpacked Debian arm64 sysroot
# (board/qemu/sysroot.sh: the .debs of board/qemu/arm64-packages.txt and their dependencies),
# for the emulated arm64 board (board/qemu/run-tests.sh --arch arm64, which configures it):
#   cmake -S . -B build-arm64 -G Ninja -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-sysroot.cmake \
#         -DFACET_FIRMWARE_ONLY=ON [-DFACET_ARM64_SYSROOT=DIR]
# Unlike cmake/aarch64-linux-gnu.cmake (the fixed-point core only, no target libraries), this
# finds OpenCV, libcamera, libav, Mesa ... in the sysroot, as a native build finds them in /usr.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
if(NOT FACET_ARM64_SYSROOT)
  if(DEFINED ENV{FACET_ARM64_SYSROOT})
    set(FACET_ARM64_SYSROOT $ENV{FACET_ARM64_SYSROOT})
  elseif(DEFINED ENV{XDG_CACHE_HOME})
    set(FACET_ARM64_SYSROOT $ENV{XDG_CACHE_HOME}/facet/qemu/arm64-sysroot/root)
  else()
    set(FACET_ARM64_SYSROOT $ENV{HOME}/.cache/facet/qemu/arm64-sysroot/root)
  endif()
endif()
if(NOT EXISTS ${FACET_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu/libc.so)
  message(FATAL_ERROR "no arm64 sysroot at ${FACET_ARM64_SYSROOT} (board/qemu/sysroot.sh makes it)")
endif()
set(FACET_ARM64_SYSROOT ${FACET_ARM64_SYSROOT} CACHE PATH "Unpacked Debian arm64 sysroot" FORCE)
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES FACET_ARM64_SYSROOT)
set(CMAKE_SYSROOT ${FACET_ARM64_SYSROOT})
set(CMAKE_FIND_ROOT_PATH ${FACET_ARM64_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
set(ENV{PKG_CONFIG_SYSROOT_DIR} ${FACET_ARM64_SYSROOT})
set(ENV{PKG_CONFIG_LIBDIR} ${FACET_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${FACET_ARM64_SYSROOT}/usr/share/pkgconfig)
# The libraries' own dependencies (NEEDED entries) are found in the sysroot at link time.
set(CMAKE_EXE_LINKER_FLAGS_INIT "-Wl,-rpath-link,${FACET_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu")
set(CMAKE_SHARED_LINKER_FLAGS_INIT "-Wl,-rpath-link,${FACET_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu")
# Debian's OpenCVConfig.cmake ships in libopencv-dev, which depends on every module (viz: VTK,
# Qt); the sysroot holds only the modules facet links, declared by cmake/sysroot-opencv/.
set(OpenCV_DIR ${CMAKE_CURRENT_LIST_DIR}/sysroot-opencv)
