# Face model, DDE shape projection, fitter, .fits files (issue 3); tool facet-model.
target_sources(facet_tracker PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/face_model.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/dde_shape.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/dde_space.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fitter.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/fits_file.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/ict_converter.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/calibration.cpp)

add_executable(facet-model ${PROJECT_SOURCE_DIR}/tracker/tools/facet_model.cpp)
target_include_directories(facet-model PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(facet-model PRIVATE facet_tracker Threads::Threads opencv_core opencv_imgproc opencv_imgcodecs)
target_compile_definitions(facet-model PRIVATE FACET_MODEL_DEFAULT="${PROJECT_SOURCE_DIR}/tracker/models/face.fmodel")
