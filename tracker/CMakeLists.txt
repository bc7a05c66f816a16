# tracker: two libraries (DESIGN §1).
#   runtime/  facet_tracker, what ships on the device: the face detector, the landmark cascades
#             (fixed-point runtime and float reference), the DDE refit and DEM, the Tracker.
#             runtime/include is its public API (tracker.h, track_result.h, face_model.h);
#             runtime/internal holds the headers only the bench and the tests may use
#             (target facet_tracker_internal), and the per-user calibration (below); no other
#             device code.
#   bench/    facet_tracker_bench, the research bench: model building, calibration, fits files, the
#             DDE space, quantisation, profiling, training, evaluation and their tools. The device
#             links only its training subset, facet_tracker_train, for the per-user calibration
#             (facetd --calibrate, docs/per-user.md); nothing on the device links the rest.
#   models/   the shipped models, installed to share/facet/models (the build tree links
#             build/share/facet/models here, so both find them the same way: hal/data.h share_dir()).

# The landmark cascade core (no OpenCV): the cross build takes it alone (cmake/cross_core.cmake),
# and facet-cost builds from its sources so that valgrind loads no OpenCV.
set(facet_landmarks_sources
  runtime/src/landmarks/shape_space.cpp
  runtime/src/landmarks/regressor.cpp
  runtime/src/landmarks/model_io.cpp
  runtime/src/landmarks/fixed_regressor.cpp
  runtime/src/landmarks/fixed_model_io.cpp
)
list(TRANSFORM facet_landmarks_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
add_library(facet_landmarks ${facet_landmarks_sources})
target_include_directories(facet_landmarks PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/runtime/include
                                                  ${CMAKE_CURRENT_SOURCE_DIR}/runtime/internal)
target_link_libraries(facet_landmarks PUBLIC facet_hal)
if(FACET_REGRESSOR_ONLY)  # cross builds: cmake/cross_core.cmake
  return()
endif()

# The runtime. Its internal headers reach only those who link facet_tracker_internal.
add_library(facet_tracker
  runtime/src/detector/face_detector.cpp
  runtime/src/landmarks/cascade.cpp
  runtime/src/model/face_model.cpp
  runtime/src/model/dde_shape.cpp
  runtime/src/model/fitter.cpp
  runtime/src/tracker/gaze.cpp
  runtime/src/tracker/refit.cpp
  runtime/src/tracker/rest_offset.cpp
  runtime/src/tracker/track_result.cpp
  runtime/src/tracker/tracker_impl.cpp
  runtime/src/tracker/neutral_translation.cpp
  runtime/src/tracker/smoothing.cpp
  runtime/src/tracker/user_tracker.cpp
)
target_include_directories(facet_tracker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/runtime/include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/runtime/internal)
target_link_libraries(facet_tracker PUBLIC facet_hal Eigen3::Eigen PRIVATE facet_landmarks
                                    opencv_core opencv_imgproc opencv_objdetect)
add_library(facet_tracker_internal INTERFACE)
target_include_directories(facet_tracker_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/runtime/internal)
target_link_libraries(facet_tracker_internal INTERFACE facet_tracker facet_landmarks Eigen3::Eigen)

# The bench: its headers are its own (bench/<area>/*.h), seen by its tools and the tests.
# facet_tracker_train: the part of the bench the device runs too — the per-user mode's calibration
# (facetd --calibrate: the user fit, the user's training set, the trainer and the quantiser;
# docs/per-user.md). facet_tracker_bench is it plus the rest of the bench.
add_library(facet_tracker_train
  bench/model/dde_space.cpp
  bench/model/fits_file.cpp
  bench/train/pairs.cpp
  bench/train/profiler.cpp
  bench/train/quantize.cpp
  bench/train/trainer.cpp
  bench/train/user_model.cpp
)
target_include_directories(facet_tracker_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(facet_tracker_train PUBLIC facet_tracker_internal Eigen3::Eigen opencv_core opencv_imgproc
                                          opencv_imgcodecs Threads::Threads)
add_library(facet_tracker_bench
  bench/model/calibration.cpp
  bench/model/ict_converter.cpp
  bench/train/face_set.cpp
  bench/eval/evaluation_tracker.cpp
)
target_link_libraries(facet_tracker_bench PUBLIC facet_tracker_train)

# facet-eval synthetic's renderer and scoring: a library, so the tracker tests use the same code
# without dlib.
add_library(facet_eval_synthetic bench/eval/eval_synthetic.cpp bench/eval/eval_robustness.cpp bench/eval/rest_jitter.cpp
                                bench/eval/synthetic_gaze.cpp bench/eval/eval_user.cpp
                                bench/eval/label_error.cpp)
target_link_libraries(facet_eval_synthetic PUBLIC facet_tracker_bench PRIVATE opencv_videoio opencv_imgcodecs)

add_executable(facet-model bench/tools/facet_model.cpp)
target_link_libraries(facet-model PRIVATE facet_tracker_bench)
add_executable(facet-profile bench/tools/facet_profile.cpp)
target_link_libraries(facet-profile PRIVATE facet_tracker_bench)
set(facet_bench_tools facet-model facet-profile)
if(NOT FACET_TRACKER_ONLY AND NOT FACET_FIRMWARE_ONLY)
  find_package(dlib REQUIRED)
  add_executable(facet-train bench/tools/facet_train.cpp)
  target_link_libraries(facet-train PRIVATE facet_tracker_bench)
  add_executable(facet-eval bench/tools/facet_eval.cpp bench/eval/eval_video.cpp bench/eval/still_head.cpp bench/eval/ced_plot.cpp
                            bench/eval/dlib_reference.cpp)
  target_link_libraries(facet-eval PRIVATE facet_eval_synthetic dlib::dlib opencv_highgui opencv_videoio)
  # Benchmark: build it in the release preset (-O3 -march=native, see the tool's --help).
  add_executable(facet-bench bench/tools/facet_bench.cpp bench/eval/dlib_reference.cpp)
  target_link_libraries(facet-bench PRIVATE facet_tracker_bench dlib::dlib opencv_videoio)
  list(APPEND facet_bench_tools facet-train facet-eval facet-bench)
endif()
# facet-cost: the callgrind harness of the fixed-point cascade and the refit. Built from the
# sources, not the libraries, so that it loads no OpenCV (valgrind 3.19 cannot run libhwy's init).
add_executable(facet-cost bench/tools/facet_cost.cpp ${facet_landmarks_sources} ${PROJECT_SOURCE_DIR}/hal/src/error.cpp
                          ${PROJECT_SOURCE_DIR}/hal/src/data.cpp runtime/src/model/face_model.cpp
                          runtime/src/model/dde_shape.cpp runtime/src/model/fitter.cpp runtime/src/tracker/refit.cpp
                          runtime/src/tracker/gaze.cpp runtime/src/tracker/track_result.cpp)
target_include_directories(facet-cost PRIVATE runtime/include runtime/internal bench ${PROJECT_SOURCE_DIR}/hal/include
                                              ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(facet-cost PRIVATE Eigen3::Eigen)
list(APPEND facet_bench_tools facet-cost)

# Install: the runtime's models with the device image, the float reference and the tools with the
# bench (cmake --install build --component runtime|bench; no component = both).
install(FILES models/landmarks_detect.qmodel models/landmarks_track.qmodel models/face.fmodel models/ICT-FaceKit-LICENSE.txt
              models/README.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/facet/models COMPONENT runtime)
install(FILES models/landmarks_reference.model DESTINATION ${CMAKE_INSTALL_DATADIR}/facet/models COMPONENT bench)
install(TARGETS ${facet_bench_tools} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT bench)
