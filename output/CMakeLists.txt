# output: the sinks that publish TrackResults (DESIGN §1, §4, §5, §6).
add_library(facet_output INTERFACE)
target_include_directories(facet_output INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(facet_output INTERFACE facet_tracker)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/display/CMakeLists.txt)
  add_subdirectory(display)
endif()
