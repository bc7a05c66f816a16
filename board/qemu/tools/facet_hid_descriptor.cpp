// facet-hid-descriptor: writes a report descriptor of facet's HID encoder (output/hid) to stdout,
// so that a gadget built by hand (the emulated board's checks) declares exactly what facetd sends.
//   facet-hid-descriptor tracking|head_tracker [--hex]
#include <cstdio>
#include <cstring>
#include <span>
#include <string>

#include "facet/output/hid.h"

int main(int argc, char** argv) {
  std::string which;
  bool hex = false;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: facet-hid-descriptor tracking|head_tracker [--hex]\n"
                  "Writes the report descriptor (raw bytes, or hex with --hex) to stdout.\n");
      return 0;
    }
    if (a == "--hex") {
      hex = true;
    } else if (which.empty() && a.rfind("--", 0) != 0) {
      which = a;
    } else {
      std::fprintf(stderr, "facet-hid-descriptor: unexpected argument '%s' (--help)\n", a.c_str());
      return 2;
    }
  }
  std::span<const uint8_t> d;
  if (which == "tracking") {
    d = facet::output::hid::tracking_report_descriptor();
  } else if (which == "head_tracker") {
    d = facet::output::hid::head_tracker_report_descriptor();
  } else {
    std::fprintf(stderr, "facet-hid-descriptor: expected tracking or head_tracker (--help)\n");
    return 2;
  }
  if (hex) {
    for (size_t i = 0; i < d.size(); ++i) std::printf("%02x%s", d[i], i + 1 < d.size() ? " " : "\n");
  } else if (std::fwrite(d.data(), 1, d.size(), stdout) != d.size()) {
    std::perror("facet-hid-descriptor: write");
    return 1;
  }
  return 0;
}
