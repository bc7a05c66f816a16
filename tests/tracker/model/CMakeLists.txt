# Face model, DDE projection, fitter and .fits tests (issue 3).
facet_add_test(tracker_model_test
  SOURCES test_face_model.cpp test_dde_shape.cpp test_fitter.cpp test_refit.cpp
  LIBS facet_tracker
  LABELS unit)
target_include_directories(tracker_model_test PRIVATE ${PROJECT_SOURCE_DIR}/tracker/src/model
  ${PROJECT_SOURCE_DIR}/tracker/src/runtime)
target_compile_definitions(tracker_model_test PRIVATE
  FACET_TEST_MODEL="${PROJECT_SOURCE_DIR}/tracker/models/face.fmodel")

facet_add_test(tracker_model_data_test
  SOURCES test_model_data.cpp
  LIBS facet_tracker
  LABELS "unit;data")
target_include_directories(tracker_model_data_test PRIVATE ${PROJECT_SOURCE_DIR}/tracker/src/model)
target_compile_definitions(tracker_model_data_test PRIVATE
  FACET_TEST_MODEL="${PROJECT_SOURCE_DIR}/tracker/models/face.fmodel")
