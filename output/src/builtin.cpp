#include "factories.h"

namespace facet::output {

void register_builtin_sinks() {
  register_sink("hid", make_hid_sink);
#ifdef FACET_HAS_FILE_SINK
  register_sink("file", make_file_sink);
#endif
#ifdef FACET_HAS_NET_SINKS
  register_sink("vmc", make_vmc_sink);
  register_sink("osf", make_osf_sink);
  register_sink("ifm", make_ifm_sink);
  register_sink("opentrack", make_opentrack_sink);
#endif
#ifdef FACET_HAS_DISPLAY_SINK
  register_sink("display", make_display_sink);
#endif
}

}  // namespace facet::output
