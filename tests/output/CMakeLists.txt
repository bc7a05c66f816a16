# Output sink suites (file, hid, net, usb, display).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/display/CMakeLists.txt)
  add_subdirectory(display)
endif()
