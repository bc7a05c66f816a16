facet_add_test(hal_core_test SOURCES test_expected.cpp test_uri.cpp LIBS facet_hal LABELS unit)
facet_add_test(hal_replay_test SOURCES test_replay.cpp LIBS facet_hal opencv_core opencv_imgcodecs LABELS "unit;data")
