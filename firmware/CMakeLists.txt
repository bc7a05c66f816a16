# firmware: facetd (the real-time loop, configuration, sinks) and the update engine (DESIGN §1, §7).
find_package(nlohmann_json 3.10 REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET GLOBAL libsystemd)

add_library(facet_firmware
  src/json_check.cpp
  src/config.cpp
  src/config_store.cpp
  src/board.cpp
  src/stats.cpp
  src/controls.cpp
  src/log.cpp
  src/loop.cpp
)
target_include_directories(facet_firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_firmware PUBLIC facet_output facet_tracker facet_hal nlohmann_json::nlohmann_json
                                     PRIVATE PkgConfig::SYSTEMD)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)

# facetd uses the real Tracker (tracker issue) and the sink registry (output issue) when this tree's
# libraries define them (Tracker::create, create_sink); until then it builds and says at run time what
# is missing. Sources without the definition are configure dependencies, so the check re-runs when
# they change.
function(facet_defines target regex out)
  set(found 0)
  get_target_property(type ${target} TYPE)
  if(NOT type STREQUAL "INTERFACE_LIBRARY")
    get_target_property(srcs ${target} SOURCES)
    get_target_property(dir ${target} SOURCE_DIR)
    foreach(s IN LISTS srcs)
      if(NOT IS_ABSOLUTE "${s}")
        set(s "${dir}/${s}")
      endif()
      if(EXISTS "${s}")
        file(STRINGS "${s}" hit REGEX "${regex}")
        if(hit)
          set(found 1)
        else()
          set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${s}")
        endif()
      endif()
    endforeach()
  endif()
  set(${out} ${found} PARENT_SCOPE)
endfunction()
facet_defines(facet_tracker "Tracker::create[ ]*\\(" FACET_HAVE_TRACKER)
facet_defines(facet_output "create_sink[ ]*\\([ ]*std::string_view" FACET_HAVE_SINKS)
message(STATUS "facetd: tracker implementation ${FACET_HAVE_TRACKER}, sink registry ${FACET_HAVE_SINKS}")

add_library(facet_facetd_wiring STATIC facetd/wiring.cpp)
target_include_directories(facet_facetd_wiring PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/facetd)
target_compile_definitions(facet_facetd_wiring PRIVATE FACET_HAVE_SINKS=${FACET_HAVE_SINKS})
target_link_libraries(facet_facetd_wiring PUBLIC facet_firmware PkgConfig::SYSTEMD PRIVATE PkgConfig::SODIUM)

add_library(facet_facetd_tracker STATIC facetd/tracker_factory.cpp)
target_compile_definitions(facet_facetd_tracker PRIVATE FACET_HAVE_TRACKER=${FACET_HAVE_TRACKER})
target_link_libraries(facet_facetd_tracker PUBLIC facet_facetd_wiring)

add_executable(facetd facetd/main.cpp)
target_link_libraries(facetd PRIVATE facet_facetd_tracker facet_facetd_wiring)

add_executable(facetd-bench bench/facetd_bench.cpp)
target_link_libraries(facetd-bench PRIVATE facet_facetd_tracker facet_facetd_wiring)
