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
