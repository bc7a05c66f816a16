#!/usr/bin/env bash
# Builds facet and runs the whole test suite with ctest; prints ctest's summary and exits non-zero
# on any failure. Tests that need ../shared/data skip with a message when it is absent.
# Then the sanitizer stage (board/host/sanitize.sh): the sanitize preset (ASan + UBSan, -O1,
# build-sanitize/) builds the hal, tracker, output and firmware test suites, facetd and the fuzz
# corpus replays, and runs their unit tests (not gl: Mesa's llvmpipe is not ASan-clean) with leak
# checks; it prints sanitize_seconds=N. FACET_SANITIZE_STAGE=0 skips it. Then the emulated board
# (board/qemu/run-tests.sh: facet's binaries against a real kernel under qemu) on an x86-64 host;
# it says why when it is skipped (FACET_SKIP_QEMU=1, another host architecture).
# Usage: board/host/test.sh [extra ctest arguments for the first run, e.g. -L unit]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
"$here/setup.sh"
cd "$root"
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 900 "$@"
# Sanitizer stage (board/host/sanitize.sh: hal, tracker, output and firmware suites and the fuzz
# corpora under ASan + UBSan).
if [ "${FACET_SANITIZE_STAGE:-1}" != 0 ]; then
  "$here/sanitize.sh"
fi
# The fixed-point regressor core cross-built for aarch64 and run under qemu-aarch64-static: its
# golden vectors must give the same bytes there (cmake/aarch64-linux-gnu.cmake; ~1 min).
if command -v aarch64-linux-gnu-g++ >/dev/null && command -v qemu-aarch64-static >/dev/null; then
  cmake --preset aarch64 >/dev/null
  cmake --build build-aarch64 -j"$(nproc)" >/dev/null
  ctest --test-dir build-aarch64 --output-on-failure --timeout 900
fi
# The emulated board: needs an x86-64 host (the guest runs this build's binaries) and the qemu
# packages of packages.txt (setup.sh installed them). Two VMs at a time (FACET_QEMU_JOBS): warm,
# 233-254 s against 371 s one at a time on this 2-core machine when quiet, 492 s at load 5-7.5
# (docs/emulated-board.md).
if [ "${FACET_SKIP_QEMU:-0}" = 1 ]; then
  echo "test: emulated board skipped: FACET_SKIP_QEMU=1"
elif [ "$(uname -m)" != x86_64 ]; then
  echo "test: emulated board skipped: the host is $(uname -m); the amd64 guest runs the host's x86-64 build"
elif ! command -v qemu-system-x86_64 >/dev/null; then
  echo "test: emulated board skipped: qemu-system-x86_64 missing (package qemu-system-x86 not installable here)"
else
  echo "test: emulated board: board/qemu/run-tests.sh --no-setup --jobs ${FACET_QEMU_JOBS:-2}"
  "$root/board/qemu/run-tests.sh" --no-setup --jobs "${FACET_QEMU_JOBS:-2}"
fi
