# USB peripheral suites (label usb): configfs gadget, FunctionFS, head tracker, control, DHCP, facetctl.
set(FACET_USB_GOLDEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/golden)
facet_add_test(usb_gadget_test SOURCES test_gadget.cpp fake_configfs.cpp LIBS facet_usb LABELS usb unit)
target_compile_definitions(usb_gadget_test PRIVATE FACET_USB_GOLDEN_DIR="${FACET_USB_GOLDEN_DIR}")
facet_add_test(usb_ffs_test SOURCES test_ffs.cpp LIBS facet_usb LABELS usb unit)
facet_add_test(usb_control_test SOURCES test_control.cpp LIBS facet_usb LABELS usb unit)
target_compile_definitions(usb_control_test PRIVATE FACET_USB_GOLDEN_DIR="${FACET_USB_GOLDEN_DIR}")
facet_add_test(usb_dhcp_test SOURCES test_dhcp.cpp LIBS facet_usb LABELS usb unit)
facet_add_test(usb_facetctl_test SOURCES test_facetctl.cpp LIBS facet_facetctl_core LABELS usb unit)
target_include_directories(usb_facetctl_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(usb_facetctl_test PRIVATE FACET_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/../golden"
                           FACET_FACETCTL_PATH="$<TARGET_FILE:facetctl>" FACET_SOURCE_DIR_FOR_TESTS="${CMAKE_SOURCE_DIR}")
add_dependencies(usb_facetctl_test facetctl)
facet_add_test(usb_hid_fields_test SOURCES test_hid_fields.cpp hid_fields.cpp LIBS facet_output LABELS usb unit)
