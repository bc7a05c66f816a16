#!/usr/bin/env bash
# The sanitizer stage of board/host/test.sh (docs/reliability.md "Sanitizers"): the sanitize
# preset (ASan + UBSan, -O1, build-sanitize/) builds the hal, tracker, output and firmware test
# suites, facetd and the fuzz corpus replays, and runs their unit tests (not gl: Mesa's llvmpipe
# is not ASan-clean) with leak checks. Prints sanitize_seconds=N (wall time of the whole stage:
# configure, build, tests). Exits non-zero on a build error or a failed test.
# Usage: board/host/sanitize.sh [extra ctest arguments, e.g. -R tracker_]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
case "${1:-}" in -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
cd "$root"
t0=$(date +%s)
sanitize_targets=(hal_core_test hal_replay_test hal_convert_test hal_v4l2_test hal_libcamera_test
  hal_robustness_test
  tracker_fixed_golden_test tracker_model_test tracker_model_data_test tracker_regressor_test
  tracker_dde_space_test tracker_rest_offset_test tracker_profiler_test
  output_pose_test output_registry_test output_hid_test output_file_test
  output_file_robustness_test output_net_test firmware_config_test firmware_loop_test
  firmware_robustness_test firmware_facetd_test fuzz_replay_config fuzz_replay_board fuzz_replay_uri
  fuzz_replay_y4m fuzz_replay_model fuzz_replay_qmodel fuzz_replay_fmodel fuzz_replay_fits fuzz_replay_image
  fuzz_replay_uvc fuzz_replay_control fuzz_replay_dfu)
cmake --preset sanitize >/dev/null
cmake --build build-sanitize -j"$(nproc)" $(printf -- '--target %s ' "${sanitize_targets[@]}") >/dev/null
# Unbuilt suites appear as *_NOT_BUILT placeholders; the bounded soak runs in test.sh's first pass.
rc=0
ctest --preset sanitize -L unit -LE gl -E '_NOT_BUILT|soak_bounded' --parallel "$(nproc)" --timeout 900 "$@" || rc=$?
echo "sanitize_seconds=$(( $(date +%s) - t0 ))"
exit "$rc"
