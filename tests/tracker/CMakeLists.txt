# Tracker suites (face model, fitter, regressor, runtime).
add_subdirectory(model)  # face model + fitter (issue 3)
facet_add_test(tracker_regressor_test SOURCES test_regressor.cpp LIBS facet_tracker_train LABELS unit)
facet_add_test(tracker_runtime_test SOURCES test_tracker.cpp LIBS facet_tracker LABELS "data;reliability")
facet_add_test(tracker_profiler_test SOURCES test_profiler.cpp LIBS facet_tracker_train LABELS "unit;data")
target_include_directories(tracker_profiler_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/tracker/model)
target_compile_definitions(tracker_profiler_test PRIVATE
  FACET_TEST_MODEL="${PROJECT_SOURCE_DIR}/tracker/models/face.fmodel")
