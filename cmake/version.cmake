# Firmware version and git hash, baked into facet_version.h. CMake re-runs (and the hash is
# refreshed) when HEAD or the branch it points to moves, so a build after a commit never reports
# the previous commit.
execute_process(COMMAND git -C ${CMAKE_SOURCE_DIR} rev-parse --short=12 HEAD
                OUTPUT_VARIABLE FACET_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT FACET_GIT_HASH)
  set(FACET_GIT_HASH "unknown")
endif()
execute_process(COMMAND git -C ${CMAKE_SOURCE_DIR} symbolic-ref -q HEAD
                OUTPUT_VARIABLE _facet_ref OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
foreach(_facet_git_file HEAD ${_facet_ref} packed-refs)
  execute_process(COMMAND git -C ${CMAKE_SOURCE_DIR} rev-parse --path-format=absolute --git-path ${_facet_git_file}
                  OUTPUT_VARIABLE _facet_path OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_facet_path AND EXISTS "${_facet_path}")
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_facet_path}")
  endif()
endforeach()
configure_file(${CMAKE_SOURCE_DIR}/cmake/facet_version.h.in ${CMAKE_BINARY_DIR}/generated/facet/facet_version.h @ONLY)
