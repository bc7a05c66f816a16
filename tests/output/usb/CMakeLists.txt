# USB peripheral suites (label usb): configfs gadget, FunctionFS, head tracker, control, DHCP, facetctl.
set(FACET_USB_GOLDEN_DIR ${CMAKE_CURRENT_SOURCE_DIR}/golden)
facet_add_test(usb_gadget_test SOURCES test_gadget.cpp fake_configfs.cpp LIBS facet_usb LABELS usb unit)
target_compile_definitions(usb_gadget_test PRIVATE FACET_USB_GOLDEN_DIR="${FACET_USB_GOLDEN_DIR}")
