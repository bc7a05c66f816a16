#include "device.h"

namespace facet::facetctl {

const char* const kUdevRule =
    "# facet face tracker (pid.codes 1209:0001): let the logged-in user open it (facetctl)\n"
    "SUBSYSTEM==\"usb\", ATTR{idVendor}==\"1209\", ATTR{idProduct}==\"0001\", MODE=\"0660\", TAG+=\"uaccess\"\n"
    "KERNEL==\"hidraw*\", ATTRS{idVendor}==\"1209\", ATTRS{idProduct}==\"0001\", MODE=\"0660\", TAG+=\"uaccess\"\n";

std::string permission_help() {
  return std::string("Install the udev rule (board/udev/70-facet.rules) and replug the device:\n"
                     "  sudo cp board/udev/70-facet.rules /etc/udev/rules.d/ && sudo udevadm control --reload && "
                     "sudo udevadm trigger\n"
                     "The rule:\n") +
         kUdevRule;
}

}  // namespace facet::facetctl
