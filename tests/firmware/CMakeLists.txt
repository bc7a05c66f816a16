# Firmware suites (facetd loop, config, update engine).
facet_add_test(firmware_config_test SOURCES test_config.cpp test_config_store.cpp test_board.cpp
               LIBS facet_firmware LABELS "unit;reliability")
facet_add_test(firmware_loop_test SOURCES test_loop.cpp test_controls.cpp
               LIBS facet_firmware LABELS "unit;reliability")
facet_add_test(firmware_facetd_test SOURCES test_facetd_process.cpp LIBS facet_firmware LABELS "unit;reliability")
target_compile_definitions(firmware_facetd_test PRIVATE FACET_FACETD_PATH="$<TARGET_FILE:facetd>")
add_dependencies(firmware_facetd_test facetd)
