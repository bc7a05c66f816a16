facet_add_test(hal_core_test SOURCES test_expected.cpp test_uri.cpp test_args.cpp test_module.cpp LIBS facet_hal LABELS unit)
facet_add_test(hal_replay_test SOURCES test_replay.cpp LIBS facet_hal opencv_core opencv_imgcodecs LABELS "unit;data")
facet_add_test(hal_convert_test SOURCES test_convert.cpp LIBS facet_hal opencv_core opencv_imgproc LABELS unit)
# The V4L2 state machine over a fake driver: needs the backend's private ioctl interface.
facet_add_test(hal_v4l2_test SOURCES test_v4l2.cpp LIBS facet_hal LABELS unit)
target_include_directories(hal_v4l2_test PRIVATE ${PROJECT_SOURCE_DIR}/hal/src)
facet_add_test(hal_libcamera_test SOURCES test_libcamera.cpp LIBS facet_hal LABELS unit)
# Hostile input to the replay camera (damaged files, absurd headers and rates).
facet_add_test(hal_robustness_test SOURCES test_replay_robustness.cpp LIBS facet_hal opencv_core opencv_imgcodecs
               LABELS "unit;reliability")
