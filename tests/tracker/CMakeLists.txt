# Tracker suites (face model, fitter, regressor, runtime).
# The landmark cascade core: also cross-built and run under qemu (cmake/cross_core.cmake).
set(fixed_labels unit)
if(CMAKE_CROSSCOMPILING)
  list(APPEND fixed_labels qemu)
endif()
facet_add_test(tracker_fixed_golden_test SOURCES test_fixed_golden.cpp counting_allocator.cpp LIBS facet_landmarks
               LABELS ${fixed_labels})
if(FACET_REGRESSOR_ONLY)
  return()
endif()
add_subdirectory(model)  # face model, fitter, refit
facet_add_test(tracker_regressor_test SOURCES test_regressor.cpp LIBS facet_tracker_bench LABELS unit)
facet_add_test(tracker_dde_space_test SOURCES test_dde_space.cpp LIBS facet_tracker_bench LABELS unit)
target_include_directories(tracker_dde_space_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
facet_add_test(tracker_face_detector_test SOURCES test_face_detector.cpp LIBS facet_tracker_bench LABELS data)
facet_add_test(tracker_runtime_test SOURCES test_tracker.cpp LIBS facet_tracker_internal LABELS "data;reliability")
facet_add_test(tracker_rest_offset_test SOURCES test_rest_offset.cpp LIBS facet_tracker_internal LABELS unit)
facet_add_test(tracker_camera_intrinsics_test SOURCES test_camera_intrinsics.cpp LIBS facet_tracker LABELS unit)
facet_add_test(tracker_gaze_test SOURCES test_gaze.cpp LIBS facet_tracker_internal LABELS unit)
facet_add_test(tracker_profiler_test SOURCES test_profiler.cpp LIBS facet_tracker_bench LABELS "unit;data")
target_include_directories(tracker_profiler_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/tracker/model)
facet_add_test(tracker_fixed_tracker_test SOURCES test_fixed_tracker.cpp counting_allocator.cpp LIBS facet_tracker_bench
               LABELS "data")
facet_add_test(tracker_eval_synthetic_test SOURCES test_eval_synthetic.cpp LIBS facet_eval_synthetic LABELS "data")
target_include_directories(tracker_eval_synthetic_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/tracker/model)
facet_add_test(tracker_robustness_test SOURCES test_robustness.cpp LIBS facet_eval_synthetic LABELS "data;reliability")
target_include_directories(tracker_robustness_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/tracker/model)
facet_add_test(tracker_user_model_test SOURCES test_user_model.cpp LIBS facet_eval_synthetic LABELS "unit;data")
target_include_directories(tracker_user_model_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/tracker/model)
facet_add_test(tracker_still_head_test SOURCES test_still_head.cpp ${PROJECT_SOURCE_DIR}/tracker/bench/eval/still_head.cpp
               LIBS facet_tracker_bench LABELS "unit")
facet_add_test(tracker_label_error_test SOURCES test_label_error.cpp LIBS facet_eval_synthetic LABELS "unit")
