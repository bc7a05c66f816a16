# tracker: face model, fitter, DDE regressor, detector, Tracker state machine (DESIGN §1, §3).
add_library(facet_tracker src/track_result.cpp)
target_include_directories(facet_tracker PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                         PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(facet_tracker PUBLIC facet_hal Eigen3::Eigen)
add_subdirectory(src/model)  # face model + fitter + facet-model (issue 3)
