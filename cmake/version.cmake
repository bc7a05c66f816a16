# Firmware version and git hash, baked into facet_version.h at configure time.
execute_process(COMMAND git -C ${CMAKE_SOURCE_DIR} rev-parse --short=12 HEAD
                OUTPUT_VARIABLE FACET_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT FACET_GIT_HASH)
  set(FACET_GIT_HASH "unknown")
endif()
configure_file(${CMAKE_SOURCE_DIR}/cmake/facet_version.h.in ${CMAKE_BINARY_DIR}/generated/facet/facet_version.h @ONLY)
