# OpenCV in the arm64 sysroot (cmake/aarch64-sysroot.cmake): the modules of Debian's libopencv-*-dev
# packages that the sysroot holds, as imported targets named like OpenCV's own (opencv_core, ...).
# Only the components asked for must exist; each one is its .so and the opencv4 include folder.
set(OpenCV_VERSION 4.6.0)
set(_facet_cv_lib ${CMAKE_SYSROOT}/usr/lib/aarch64-linux-gnu)
set(OpenCV_INCLUDE_DIRS ${CMAKE_SYSROOT}/usr/include/opencv4)
set(OpenCV_LIBS "")
foreach(_m core imgproc imgcodecs videoio objdetect calib3d features2d flann)
  if(EXISTS ${_facet_cv_lib}/libopencv_${_m}.so AND NOT TARGET opencv_${_m})
    add_library(opencv_${_m} SHARED IMPORTED)
    set_target_properties(opencv_${_m} PROPERTIES IMPORTED_LOCATION ${_facet_cv_lib}/libopencv_${_m}.so
      INTERFACE_INCLUDE_DIRECTORIES ${OpenCV_INCLUDE_DIRS})
  endif()
endforeach()
set(OpenCV_FOUND TRUE)
foreach(_m ${OpenCV_FIND_COMPONENTS})
  if(TARGET opencv_${_m})
    list(APPEND OpenCV_LIBS opencv_${_m})
  else()
    set(OpenCV_FOUND FALSE)
    set(OpenCV_NOT_FOUND_MESSAGE "OpenCV module ${_m}: no ${_facet_cv_lib}/libopencv_${_m}.so (add libopencv-${_m}-dev to board/qemu/arm64-packages.txt)")
  endif()
endforeach()
