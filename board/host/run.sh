#!/usr/bin/env bash
# The main job on the host board: runs the firmware on this PC, `facetd --board host` — a webcam
# (v4l2:/dev/video0) until Ctrl-C if one is present, else the sample clip once in real time, ending
# by itself at the end of the clip. Outputs (from the file sink of board/host/config.json):
# out/results.jsonl, out/overlay.mp4 and out/avatar.mp4 (display sink). Builds first when needed.
# Usage: board/host/run.sh [extra facetd arguments, e.g. --camera 'replay:clip.mp4' --log-level debug]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
"$here/setup.sh"
cd "$root"
mkdir -p out
exec build/bin/facetd --board host "$@"
