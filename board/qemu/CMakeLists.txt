# Helpers of the emulated board's checks (board/qemu/checks/).
add_executable(facet-hid-descriptor tools/facet_hid_descriptor.cpp)
target_link_libraries(facet-hid-descriptor PRIVATE facet_output)
add_executable(facet-v4l2-feed tools/facet_v4l2_feed.cpp)
target_link_libraries(facet-v4l2-feed PRIVATE facet_hal)
