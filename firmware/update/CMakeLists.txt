# update/: signed images, the A/B streaming install, boot state, health, and their tools
# (DESIGN §7; docs/updates.md).
add_library(facet_update STATIC
  image.cpp
  storage.cpp
  sim_disk.cpp
  boot_state.cpp
  installer.cpp
  health.cpp
  device.cpp
  powercut.cpp
  service.cpp
)
target_link_libraries(facet_update PUBLIC facet_firmware facet_usb PRIVATE PkgConfig::SODIUM)

add_executable(facet-image facet_image_main.cpp)
target_link_libraries(facet-image PRIVATE facet_update)

install(TARGETS facet-image RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

add_executable(facet-powercut facet_powercut_main.cpp)
target_link_libraries(facet-powercut PRIVATE facet_update)

# The streaming install against the raw write speed of the slot file (docs/updates.md "Throughput").
add_executable(facet-update-bench ${PROJECT_SOURCE_DIR}/firmware/bench/update_bench.cpp)
target_link_libraries(facet-update-bench PRIVATE facet_update)
