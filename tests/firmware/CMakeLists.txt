# Firmware suites (facetd loop, config, update engine).
facet_add_test(firmware_config_test SOURCES test_config.cpp test_config_store.cpp test_board.cpp
               LIBS facet_firmware LABELS "unit;reliability")
facet_add_test(firmware_loop_test SOURCES test_loop.cpp test_controls.cpp
               LIBS facet_firmware LABELS "unit;reliability")
