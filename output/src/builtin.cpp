#include "factories.h"

namespace facet::output {

void register_builtin_sinks() {
  register_sink("hid", make_hid_sink);
  register_sink("file", make_file_sink);
  register_sink("vmc", make_vmc_sink);
  register_sink("osf", make_osf_sink);
  register_sink("ifm", make_ifm_sink);
  register_sink("opentrack", make_opentrack_sink);
  register_sink("display", make_display_sink);
}

}  // namespace facet::output
