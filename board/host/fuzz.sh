#!/usr/bin/env bash
# Runs the libFuzzer targets of tests/fuzz one after another (nice -n 19), each for SECONDS of
# its own CPU time (user + sys, measured by /usr/bin/time), after building them with the fuzz
# preset (clang-14, ASan + UBSan, build-fuzz/). libFuzzer's -max_total_time is wall time, so on a
# loaded machine a target is run again (from the corpus it kept), for the wall time its CPU share
# so far says is needed, until its CPU time reaches SECONDS.
# Each run starts from the checked-in corpus plus what earlier runs kept (build-fuzz/corpus/NAME,
# not committed); a crashing input is saved in build-fuzz/crashes/NAME/.
# Usage: board/host/fuzz.sh [--seconds N] [TARGET...]    (default: 300 CPU-s each, every target)
# Prints per target: fuzz=NAME cpu_seconds=C wall_seconds=W runs=R execs=N edges=N features=N
# corpus=N crashed=0|1 (execs summed over the runs; edges, features, corpus from the last run's
# last status line) and last: fuzz_targets=N crashed=N cpu_seconds_each=S. Exits 1 if any crashed.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
seconds=300
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds)
      [ $# -ge 2 ] || { echo "fuzz.sh: --seconds needs a value" >&2; exit 2; }
      [[ "$2" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: --seconds '$2': expected a whole number >= 1" >&2; exit 2; }
      seconds=$2; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option '$1'" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
known=$(cd "$root/tests/fuzz" && ls fuzz_*.cpp | sed 's/^fuzz_//; s/\.cpp$//')
[ ${#targets[@]} -gt 0 ] || read -r -a targets <<< "$(echo $known)"
for t in "${targets[@]}"; do
  grep -qx "$t" <<< "$known" || { echo "fuzz.sh: unknown target '$t' (known: $(echo $known))" >&2; exit 2; }
done

cd "$root"
[ -x /usr/bin/time ] || { echo "fuzz.sh: needs /usr/bin/time (package time) to measure CPU time" >&2; exit 2; }
if ! command -v clang++-14 >/dev/null || [ -z "$(ls /usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a 2>/dev/null)" ]; then
  echo "fuzz.sh: needs clang-14 and libFuzzer: apt-get install clang-14 libclang-rt-14-dev" >&2
  exit 2
fi
cmake --preset fuzz >/dev/null
cmake --build build-fuzz -j2 $(printf -- '--target fuzz_%s ' "${targets[@]}") >/dev/null
crashed=0
for t in "${targets[@]}"; do
  corpus=build-fuzz/corpus/$t crashes=build-fuzz/crashes/$t log=build-fuzz/fuzz_$t.log
  mkdir -p "$corpus" "$crashes"
  : >"$log"
  rc=0 runs=0 cpu_ms=0 wall_ms=0 execs=0
  # Repeat until the fuzzer's CPU time reaches the budget (at most 50 runs: a machine so loaded
  # that 50 runs give less is reported as it is, with the CPU time it got).
  while [ "$rc" -eq 0 ] && [ "$cpu_ms" -lt $((seconds * 1000)) ] && [ "$runs" -lt 50 ]; do
    # The next run's wall time: what is left of the budget at the CPU share the earlier runs got
    # (each run reloads the corpus, so few long runs waste less than many short ones).
    left=$(( seconds - cpu_ms / 1000 ))
    [ "$cpu_ms" -eq 0 ] || left=$(( (left * wall_ms + cpu_ms - 1) / cpu_ms ))
    [ "$left" -le $((seconds * 20)) ] || left=$((seconds * 20))
    runs=$((runs + 1))
    echo "=== fuzz.sh run $runs: -max_total_time=$left" >>"$log"
    nice -n 19 /usr/bin/time -f 'fuzz.sh-time: %e %U %S' -a -o "$log.time" \
      build-fuzz/bin/fuzz_"$t" -max_total_time="$left" -print_final_stats=1 -timeout=10 \
      -rss_limit_mb=2048 -artifact_prefix="$crashes/" "$corpus" "tests/fuzz/corpus/$t" \
      </dev/null >>"$log" 2>&1 || rc=$?
    # /usr/bin/time prints seconds with 2 decimals: "12.34" -> 1234 centiseconds (base 10).
    read -r e u sy < <(sed -n 's/^fuzz.sh-time: //p' "$log.time" | tail -1) || true
    rm -f "$log.time"
    [ -n "${sy:-}" ] || { echo "fuzz.sh: $t: /usr/bin/time gave no figures" >&2; rc=1; break; }
    wall_ms=$(( wall_ms + 10#${e/./} * 10 ))
    cpu_ms=$(( cpu_ms + 10#${u/./} * 10 + 10#${sy/./} * 10 ))
    n=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    execs=$(( execs + ${n:-0} ))
    echo "=== fuzz.sh run $runs: wall ${e}s cpu $u+${sy}s exit $rc" >>"$log"
  done
  last=$(grep -E '^#[0-9]+' "$log" | tail -1 || true)
  edges=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<< "$last")
  features=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<< "$last")
  units=$(sed -n 's/.* corp: \([0-9]*\).*/\1/p' <<< "$last")
  bad=$([ "$rc" -eq 0 ] && echo 0 || echo 1)
  crashed=$((crashed + bad))
  echo "fuzz=$t cpu_seconds=$((cpu_ms / 1000)) wall_seconds=$((wall_ms / 1000)) runs=$runs execs=$execs edges=${edges:-0} features=${features:-0} corpus=${units:-0} crashed=$bad"
  [ "$bad" -eq 0 ] || { echo "fuzz.sh: $t failed (exit $rc); see $log and $crashes/" >&2; tail -20 "$log" >&2; }
done
echo "fuzz_targets=${#targets[@]} crashed=$crashed cpu_seconds_each=$seconds"
[ "$crashed" -eq 0 ]
