#!/usr/bin/env bash
# The main job on the host board: runs the firmware on this PC (a webcam if there is one, else the
# sample clip). Builds first when needed.
# Usage: board/host/run.sh [extra arguments]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
"$here/setup.sh"
cd "$root"
if [ -e /dev/video0 ]; then
  uri="v4l2:/dev/video0"
else
  uri="replay:build/samples/franck.mp4?pace=fast"
fi
exec build/bin/facet-hal-probe "$@" "$uri"
