# firmware: facetd (the real-time loop, configuration, sinks) and the update engine (DESIGN §1, §7).
find_package(nlohmann_json 3.10 REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)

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
