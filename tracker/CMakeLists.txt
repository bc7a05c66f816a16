# tracker: face model, fitter, DDE regressor, detector, Tracker state machine (DESIGN §1, §3).

# The regressor runtime: no OpenCV, so a cross build can take it alone (issue 5).
set(facet_regressor_sources
  src/regressor/shape_space.cpp
  src/regressor/regressor.cpp
  src/regressor/model_io.cpp
  src/regressor/fixed_regressor.cpp
  src/regressor/fixed_model_io.cpp
)
add_library(facet_regressor ${facet_regressor_sources})
target_include_directories(facet_regressor PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(facet_regressor PUBLIC facet_hal)
target_compile_definitions(facet_regressor PRIVATE FACET_TRACKER_MODEL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
# facet-cost: the callgrind harness of the fixed-point cascade (tools/facet_cost.cpp). Built from the
# sources, not facet_regressor, so that it loads no OpenCV (valgrind cannot run libhwy's init).
if(NOT CMAKE_CROSSCOMPILING)  # valgrind runs on the host
  add_executable(facet-cost tools/facet_cost.cpp ${facet_regressor_sources} ${PROJECT_SOURCE_DIR}/hal/src/error.cpp
                            src/model/face_model.cpp src/model/dde_shape.cpp src/model/fitter.cpp src/model/fits_file.cpp
                            src/runtime/refit.cpp src/track_result.cpp)
  target_include_directories(facet-cost PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR}/src
                                                ${PROJECT_SOURCE_DIR}/hal/include)
  target_link_libraries(facet-cost PRIVATE Eigen3::Eigen)
  target_compile_definitions(facet-cost PRIVATE FACET_TRACKER_MODEL_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
endif()
if(FACET_REGRESSOR_ONLY)  # cross builds: cmake/cross_core.cmake
  return()
endif()

# Float model -> fixed-point model (Eigen eigensolver): facet-train quantize, and Cascade::load
# (Tracker::create, facet-eval).
add_library(facet_regressor_quantize src/regressor/quantize.cpp src/regressor/cascade.cpp)
target_link_libraries(facet_regressor_quantize PUBLIC facet_regressor PRIVATE Eigen3::Eigen)

add_library(facet_tracker src/track_result.cpp src/detector/face_detector.cpp
                          src/runtime/tracker_impl.cpp src/runtime/refit.cpp src/runtime/rest_offset.cpp
                          src/track_result.cpp)
target_include_directories(facet_tracker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_tracker PUBLIC facet_hal facet_regressor facet_regressor_quantize Eigen3::Eigen
                                    PRIVATE opencv_core opencv_imgproc opencv_objdetect)
add_subdirectory(src/model)  # face model + fitter + facet-model (issue 3)

# Training (pairs, fern training, face folders): tools and tests only.
add_library(facet_tracker_train
  train/trainer.cpp
  train/pairs.cpp
  train/face_set.cpp
  train/profiler.cpp
)
target_include_directories(facet_tracker_train PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(facet_tracker_train PUBLIC facet_tracker facet_regressor Eigen3::Eigen
                                          opencv_core opencv_imgproc opencv_imgcodecs Threads::Threads)

# Face profiling (issue 13): new views of the fitted training faces.
add_executable(facet-profile tools/facet_profile.cpp)
target_link_libraries(facet-profile PRIVATE facet_tracker_train)
target_compile_definitions(facet-profile PRIVATE FACET_MODEL_DEFAULT="${PROJECT_SOURCE_DIR}/tracker/models/face.fmodel")

# facet-eval synthetic's renderer and scoring (tools/eval_synthetic.h): a library, so the tracker
# tests use the same code without dlib.
add_library(facet_eval_synthetic tools/eval_synthetic.cpp)
target_link_libraries(facet_eval_synthetic PUBLIC facet_tracker_train PRIVATE opencv_videoio opencv_imgcodecs)

if(NOT FACET_TRACKER_ONLY)
  add_executable(facet-train tools/facet_train.cpp)
  target_link_libraries(facet-train PRIVATE facet_tracker_train)
  find_package(dlib REQUIRED)
  add_executable(facet-eval tools/facet_eval.cpp tools/eval_video.cpp tools/ced_plot.cpp tools/dlib_reference.cpp)
  target_link_libraries(facet-eval PRIVATE facet_tracker_train facet_eval_synthetic dlib::dlib opencv_highgui opencv_videoio)
  # Benchmark: build it in the release preset (-O3 -march=native, see docs in the tool's --help).
  add_executable(facet-bench tools/facet_bench.cpp tools/dlib_reference.cpp)
  target_link_libraries(facet-bench PRIVATE facet_tracker_train dlib::dlib opencv_videoio)
endif()
