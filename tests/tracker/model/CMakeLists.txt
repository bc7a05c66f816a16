# Face model, DDE projection, fitter, refit and .fits tests.
facet_add_test(tracker_model_test
  SOURCES test_face_model.cpp test_dde_shape.cpp test_fitter.cpp test_refit.cpp
  LIBS facet_tracker_bench
  LABELS unit)

facet_add_test(tracker_model_data_test
  SOURCES test_model_data.cpp
  LIBS facet_tracker_bench
  LABELS "unit;data")
