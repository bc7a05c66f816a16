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
  src/user_file.cpp
)
target_include_directories(facet_firmware PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                          PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_firmware PUBLIC facet_output facet_tracker facet_hal nlohmann_json::nlohmann_json
                                     PRIVATE PkgConfig::SYSTEMD)
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)
target_link_libraries(facet_firmware PRIVATE PkgConfig::SODIUM)  # the user file's checksum
add_subdirectory(update)

add_library(facet_facetd_wiring STATIC facetd/wiring.cpp facetd/usb_peripheral.cpp)
target_include_directories(facet_facetd_wiring PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/facetd)
target_link_libraries(facet_facetd_wiring PUBLIC facet_firmware facet_usb facet_update PkgConfig::SYSTEMD PRIVATE PkgConfig::SODIUM)

add_library(facet_facetd_tracker STATIC facetd/tracker_factory.cpp)
target_link_libraries(facet_facetd_tracker PUBLIC facet_facetd_wiring)

# facetd --calibrate and the selected user's tracker (the per-user mode, docs/per-user.md): the
# on-device trainer (facet_tracker_train).
add_library(facet_facetd_calibrate STATIC facetd/calibrate.cpp facetd/calibrate_screen.cpp)
target_link_libraries(facet_facetd_calibrate PUBLIC facet_facetd_wiring facet_tracker_train facet_display)

add_executable(facetd facetd/main.cpp)
target_link_libraries(facetd PRIVATE facet_facetd_calibrate facet_facetd_tracker facet_facetd_wiring)

add_executable(facetd-bench bench/facetd_bench.cpp)
target_link_libraries(facetd-bench PRIVATE facet_facetd_tracker facet_facetd_wiring)

# facet-gadget: the USB peripheral alone (gadget, FunctionFS, NCM/DHCP), for scripts and bring-up.
add_executable(facet-gadget facetd/gadget_main.cpp)
target_link_libraries(facet-gadget PRIVATE facet_facetd_wiring)

# Install: facetd and the board profiles (share/facet/boards/<name>/{board.json,config.json}).
install(TARGETS facetd facet-gadget RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(TARGETS facetd-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT bench)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/board/ DESTINATION ${CMAKE_INSTALL_DATADIR}/facet/boards COMPONENT runtime
        FILES_MATCHING PATTERN "board.json" PATTERN "config.json")
