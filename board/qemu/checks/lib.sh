# Sourced by the in-guest check scripts (bash, in the chroot over the host's root).
# Protocol on the results port ($FACET_PORT, a virtio serial port the host reads line by line):
#   FACET-PLAN name...             the checks this script will report (one missing = failed)
#   FACET-RESULT PASS name | FAIL name: reason | PENDING name: why
#   FACET-HOST request args        a request to the host harness (screendump TAG); the host
#                                  answers on the same port with FACET-REPLY ok|error ...
#   FACET-DONE                     the script ended normally
# Environment: FACET_RUN (the run folder: inputs the host put there, screendumps) and FACET_PORT
# from init; FACET_ROOT (the clone) and FACET_BUILD (its build folder) from $FACET_RUN/guest.env.

set -uo pipefail
: "${FACET_RUN:?FACET_RUN is not set (set by init from facet.run=)}"
# shellcheck disable=SC1091
. "$FACET_RUN/guest.env"
: "${FACET_ROOT:?}" "${FACET_BUILD:?}" "${FACET_PORT:=}"
bin=$FACET_BUILD/bin
export LC_ALL=C
# The sample clip where the camera is only a source (HID, USB, DFU, display, the loopback feeder):
# franck.y4m, the clip's first 300 frames' luma that run-tests.sh writes with facet-v4l2-feed; a
# .y4m replays without hal's video module (OpenCV videoio/FFmpeg, ~180 more libraries to load:
# facet/hal/module.h). facetd-replay-track plays franck.mp4 itself, through that module.
clip_y4m=$FACET_RUN/franck.y4m
[ -s "$clip_y4m" ] || clip_y4m=$FACET_RUN/franck.mp4
# The port stays open for the script's life: closing it drops what the host sent and was not read.
# init opens it once as fd 7 for all the VM's scripts: a virtio port opens only once at a time, and
# a daemon a script started (udevd) keeps the fd it inherited. Opened here when init did not.
if [ -n "$FACET_PORT" ] && ! { true >&7; } 2> /dev/null; then
  exec 7<> "$FACET_PORT" || { echo "cannot open the results port $FACET_PORT"; FACET_PORT=""; }
fi

# Writes a protocol line to the results port (and the console, for the log).
say() {
  echo "$*"
  [ -n "$FACET_PORT" ] && echo "$*" >&7
  return 0
}

plan() { say "FACET-PLAN $*"; }

# A failing check calls die with the reason; the runner reports it.
die() {
  echo "$*" > "/tmp/check.reason"
  exit 1
}

# A check that finds the code it needs missing in facet (not broken) ends with skip_pending WHY:
# reported PENDING, which does not count as passed.
skip_pending() {
  echo "$*" > "/tmp/check.pending"
  exit 3
}

# check NAME FUNCTION [ARGS]: runs FUNCTION ARGS in a subshell with `set -e` and reports PASS or FAIL. The
# reason is what FUNCTION passed to die, else the failing command's exit status and the last line
# of its output. The output is kept in /tmp/NAME.log (copied to /out, the host's run folder, when
# writable) and printed on the console on failure.
check() {
  local name=$1 fn=$2 rc reason
  shift 2
  rm -f /tmp/check.reason /tmp/check.pending
  echo "--- check $name (guest uptime $(cut -d" " -f1 /proc/uptime) s)"
  set +e
  (
    set -e
    "$fn" "$@"
  ) > "/tmp/$name.log" 2>&1
  rc=$?
  [ -w /out ] && cp "/tmp/$name.log" /out/ 2>/dev/null
  if [ $rc -eq 0 ]; then
    say "FACET-RESULT PASS $name"
  elif [ $rc -eq 3 ] && [ -s /tmp/check.pending ]; then
    say "FACET-RESULT PENDING $name: $(cat /tmp/check.pending)"
  else
    reason=$(cat /tmp/check.reason 2>/dev/null)
    [ -n "$reason" ] || reason="exit status $rc: $(tail -n 1 "/tmp/$name.log")"
    sed 's/^/  | /' "/tmp/$name.log" | tail -n 40
    say "FACET-RESULT FAIL $name: $reason"
  fi
}

pending() { say "FACET-RESULT PENDING $1: $2"; }

done_() { say "FACET-DONE"; }

# host_request REQUEST ARGS...: asks the host harness and prints its answer (after "FACET-REPLY ").
host_request() {
  local line
  [ -n "$FACET_PORT" ] || { echo "error no results port"; return 0; }
  echo "FACET-HOST $*" >&2
  echo "FACET-HOST $*" >&7
  while IFS= read -r -u 7 line; do
    case "$line" in
      FACET-REPLY\ *) echo "${line#FACET-REPLY }"; return 0 ;;
    esac
  done
  echo "error the port closed"
}

# wait_for SECONDS COMMAND...: retries COMMAND every 0.2 s until it succeeds or SECONDS pass. The
# bound only keeps a broken guest from hanging the run; no check asserts on the time taken.
wait_for() {
  local limit=$1 i=0
  shift
  while ! "$@" 2>/dev/null; do
    i=$((i + 1))
    [ $i -lt $((limit * 5)) ] || return 1
    sleep 0.2
  done
}

# key=value from a summary line: kv KEY < text
kv() { sed -n "s/.*\b$1=\([^ ]*\).*/\1/p" | tail -n 1; }

# spawn NAME OUT ERR COMMAND...: runs COMMAND in the background (stdout to OUT, stderr to ERR);
# /tmp/NAME.pid holds its pid and, once it has ended, /tmp/NAME.rc its exit status (128 + N:
# killed by signal N). A wrapper subshell waits for it, so the status is known even after the check
# that started it has ended (a daemon reparented to init leaves no status to read).
spawn() {
  local name=$1 out=$2 err=$3
  shift 3
  rm -f "/tmp/$name.pid" "/tmp/$name.rc"
  (
    set +e
    "$@" > "$out" 2> "$err" < /dev/null &
    echo $! > "/tmp/$name.pid.new" && mv "/tmp/$name.pid.new" "/tmp/$name.pid"
    wait $!
    echo $? > "/tmp/$name.rc.new" && mv "/tmp/$name.rc.new" "/tmp/$name.rc"
  ) &
  wait_for 30 test -s "/tmp/$name.pid" || die "$name: no pid after starting $1"
}

# threads_of PID: each thread's name and the kernel function it sleeps in (what a stop waits for).
threads_of() {
  local t
  for t in /proc/$1/task/*; do
    printf '%s:%s ' "$(cat "$t/comm" 2>/dev/null)" "$(cat "$t/wchan" 2>/dev/null)"
  done
}

# stop_spawned NAME SECONDS: SIGTERM to what spawn NAME started, then waits up to SECONDS for its
# exit status and prints it with the time the stop took. Fails when it does not end, when a signal
# killed it (with the kernel's lines about it: a crash while stopping leaves no log line of its
# own) or when the status is not 0. The bound keeps a broken run from hanging; no time is asserted.
stop_spawned() {
  local name=$1 limit=$2 pid t0 rc
  pid=$(cat "/tmp/$name.pid")
  t0=$(date +%s.%N)
  kill -TERM "$pid" || die "$name (pid $pid) was not running: exit status $(cat "/tmp/$name.rc" 2>/dev/null || echo unknown)"
  wait_for 5 test -s "/tmp/$name.rc" || echo "$name: still running 5 s after SIGTERM; threads: $(threads_of "$pid")"
  wait_for "$limit" test -s "/tmp/$name.rc" ||
    die "$name (pid $pid) did not exit within $limit s of SIGTERM; its threads (name:wait channel): $(threads_of "$pid")"
  rc=$(cat "/tmp/$name.rc")
  echo "$name: exit status $rc, $(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }') s after SIGTERM"
  if [ "$rc" -ge 128 ]; then
    die "$name was killed by signal $((rc - 128)) ($(kill -l $((rc - 128)) 2>/dev/null)) after SIGTERM: $(dmesg | grep -E "\[$pid\]|segfault|trap" | tail -n 2 | tr '\n' ' ')"
  fi
  [ "$rc" -eq 0 ] || die "$name ended with exit status $rc after SIGTERM"
}
