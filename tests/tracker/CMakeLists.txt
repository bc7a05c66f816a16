# Tracker suites (face model, fitter, regressor, runtime).
add_subdirectory(model)  # face model + fitter (issue 3)
facet_add_test(tracker_regressor_test SOURCES test_regressor.cpp LIBS facet_tracker_train LABELS unit)
facet_add_test(tracker_runtime_test SOURCES test_tracker.cpp LIBS facet_tracker LABELS "data;reliability")
