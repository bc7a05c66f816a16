#!/usr/bin/env bash
# Builds facet and runs the whole test suite with ctest; prints ctest's summary and exits non-zero
# on any failure. Tests that need ../shared/data skip with a message when it is absent.
# Usage: board/host/test.sh [extra ctest arguments, e.g. -L unit]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
"$here/setup.sh"
cd "$root"
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 900 "$@"
# The fixed-point regressor core cross-built for aarch64 and run under qemu-aarch64-static: its
# golden vectors must give the same bytes there (cmake/aarch64-linux-gnu.cmake; ~1 min).
if command -v aarch64-linux-gnu-g++ >/dev/null && command -v qemu-aarch64-static >/dev/null; then
  cmake --preset aarch64 >/dev/null
  cmake --build build-aarch64 -j"$(nproc)" >/dev/null
  ctest --test-dir build-aarch64 --output-on-failure --timeout 900
fi
