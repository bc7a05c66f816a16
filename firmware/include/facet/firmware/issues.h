#pragma once
// Issues: every problem found while validating a config or board file, each naming the field path
// ("camera.reopen.max_ms") so that --check-config can report them all at once, not only the first.
// A plain value type; not thread-safe (one validator fills it).

#include <string>
#include <vector>

#include "facet/hal/error.h"

namespace facet::firmware {

struct Issue {
  std::string path;     // dotted field path; "" for the file as a whole
  std::string message;  // what is wrong, e.g. "5000 is out of range [0, 1000]"

  std::string to_string() const { return path.empty() ? message : path + ": " + message; }
};

using Issues = std::vector<Issue>;

// One EINVAL Error whose message lists every issue ("file: a: ...; b: ..."), for Result APIs.
Error issues_error(const std::string& what, const Issues& issues);

}  // namespace facet::firmware
