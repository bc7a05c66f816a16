# Helpers of the emulated board's checks (board/qemu/checks/).
add_executable(facet-hid-descriptor tools/facet_hid_descriptor.cpp)
target_link_libraries(facet-hid-descriptor PRIVATE facet_output)
