#!/usr/bin/env bash
# Builds facet and runs the whole test suite with ctest; prints ctest's summary and exits non-zero
# on any failure. Tests that need ../shared/data skip with a message when it is absent.
# Then the sanitizer stage: the sanitize preset (ASan + UBSan, -O1, build-sanitize/) builds the
# hal, output and firmware test suites, facetd and the fuzz corpus replays, and runs their unit
# tests (not gl: Mesa's llvmpipe is not ASan-clean) with leak checks; it prints
# sanitize_seconds=N. FACET_SANITIZE_STAGE=0 skips it. Then the emulated board
# (board/qemu/run-tests.sh: facet's binaries against a real kernel under qemu) on an x86-64 host;
# it says why when it is skipped (FACET_SKIP_QEMU=1, another host architecture).
# Usage: board/host/test.sh [extra ctest arguments for the first run, e.g. -L unit]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
"$here/setup.sh"
cd "$root"
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 900 "$@"
# Sanitizer stage. The tracker's own suites are left out: at -O1 under ASan its training tests
# alone exceed CI's budget; the tracker library is still built instrumented and exercised through
# the firmware and output suites.
if [ "${FACET_SANITIZE_STAGE:-1}" != 0 ]; then
  t0=$(date +%s)
  sanitize_targets=(hal_core_test hal_replay_test hal_convert_test hal_v4l2_test hal_libcamera_test
    hal_robustness_test output_pose_test output_registry_test output_hid_test output_file_test
    output_file_robustness_test output_net_test firmware_config_test firmware_loop_test
    firmware_robustness_test firmware_facetd_test fuzz_replay_config fuzz_replay_board fuzz_replay_uri
    fuzz_replay_y4m fuzz_replay_model fuzz_replay_qmodel fuzz_replay_fmodel fuzz_replay_fits fuzz_replay_image
    fuzz_replay_uvc)
  cmake --preset sanitize >/dev/null
  cmake --build build-sanitize -j"$(nproc)" $(printf -- '--target %s ' "${sanitize_targets[@]}") >/dev/null
  # Unbuilt suites appear as *_NOT_BUILT placeholders; the bounded soak runs in the first pass.
  ctest --preset sanitize -L unit -LE gl -E '_NOT_BUILT|soak_bounded' --parallel "$(nproc)" --timeout 900
  echo "sanitize_seconds=$(( $(date +%s) - t0 ))"
fi
# The fixed-point regressor core cross-built for aarch64 and run under qemu-aarch64-static: its
# golden vectors must give the same bytes there (cmake/aarch64-linux-gnu.cmake; ~1 min).
if command -v aarch64-linux-gnu-g++ >/dev/null && command -v qemu-aarch64-static >/dev/null; then
  cmake --preset aarch64 >/dev/null
  cmake --build build-aarch64 -j"$(nproc)" >/dev/null
  ctest --test-dir build-aarch64 --output-on-failure --timeout 900
fi
# The emulated board: needs an x86-64 host (the guest runs this build's binaries) and the qemu
# packages of packages.txt (setup.sh installed them); 11-14 min on this loaded 2-core machine,
# cold or warm (docs/emulated-board.md).
if [ "${FACET_SKIP_QEMU:-0}" = 1 ]; then
  echo "test: emulated board skipped: FACET_SKIP_QEMU=1"
elif [ "$(uname -m)" != x86_64 ]; then
  echo "test: emulated board skipped: the host is $(uname -m); the amd64 guest runs the host's x86-64 build"
elif ! command -v qemu-system-x86_64 >/dev/null; then
  echo "test: emulated board skipped: qemu-system-x86_64 missing (package qemu-system-x86 not installable here)"
else
  "$root/board/qemu/run-tests.sh" --no-setup
fi
