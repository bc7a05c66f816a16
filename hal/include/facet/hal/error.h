#pragma once
// Error: what every module API returns instead of throwing (DESIGN §2, §8).
// `code` is an errno value (ENOENT, EINVAL, ENODEV, ETIMEDOUT, ...); `message` names the file,
// field or device the error is about. Cheap to move; copy only on the error path.

#include <cerrno>
#include <string>
#include <utility>

#include "facet/hal/expected.h"

namespace facet {

struct Error {
  int code = EINVAL;
  std::string message;

  Error() = default;
  Error(int c, std::string msg) : code(c), message(std::move(msg)) {}

  // "ENOENT: replay: cannot open 'x.mp4'" style text for logs and tool output.
  std::string to_string() const;
};

// Shorthand for the error branch: `return fail(ENOENT, "cannot open " + path);`
inline unexpected<Error> fail(int code, std::string message) {
  return unexpected<Error>(Error(code, std::move(message)));
}

// The errno symbol for a code ("ENOENT"), or the number as text when it has no name here.
std::string errno_name(int code);

template <typename T>
using Result = expected<T, Error>;

}  // namespace facet
