#!/usr/bin/env bash
# Installs the build into a temporary prefix (cmake --install --component runtime), then checks,
# from a working folder outside both trees and with every facet override unset, that the installed
# facetd holds no path of the source or build tree's models, names its models under the prefix, and
# tracks a clip with them.
# Usage: install_tracks_clip.sh BUILD_DIR SOURCE_DIR CLIP
set -euo pipefail
build=$1 src=$2 clip=$3
[ -s "$clip" ] || { echo "SKIP: no clip at $clip"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
prefix=$tmp/prefix
cmake --install "$build" --prefix "$prefix" --component runtime >/dev/null
unset FACET_MODEL_DIR FACET_SHARE_DIR FACET_BOARD_DIR
for f in bin/facetd share/facet/models/landmarks_detect.qmodel share/facet/models/landmarks_track.qmodel \
         share/facet/models/face.fmodel share/facet/boards/host/board.json share/facet/boards/host/config.json; do
  [ -e "$prefix/$f" ] || { echo "FAIL: $f not installed"; exit 1; }
done
[ -e "$prefix/share/facet/models/landmarks_reference.model" ] && { echo "FAIL: the float reference is in the runtime component"; exit 1; }

for tree in "$src" "$build"; do
  if grep -aq "$tree/tracker/models\|$tree/share/facet" "$prefix/bin/facetd"; then
    echo "FAIL: the installed facetd holds a path into $tree"; exit 1
  fi
done
cd "$tmp"
version=$("$prefix/bin/facetd" --version | tail -1)
for role in detect tracking face; do
  path=$(sed -n "s/.* ${role}_model=\([^ ]*\).*/\1/p" <<<"$version")
  case "$path" in
    "$prefix"/share/facet/models/*) ;;
    *) echo "FAIL: $role model '$path' is not under the prefix ($version)"; exit 1 ;;
  esac
done
cat > cfg.json <<JSON
{"schema_version": 1, "board": "host", "camera": {"uri": "replay:$clip?pace=realtime"},
 "sinks": {"file": {"jsonl": "$tmp/results.jsonl"}}}
JSON
"$prefix/bin/facetd" --board host --config cfg.json --max-frames 120 > run.out 2> run.err || {
  echo "FAIL: installed facetd exited $?"; tail -5 run.err; exit 1; }
tracked=$(grep -c '"state":"tracking"' "$tmp/results.jsonl" || true)
lines=$(wc -l < "$tmp/results.jsonl")
echo "installed facetd: $lines results, $tracked tracking; $(tail -1 run.out)"
[ "$lines" -ge 100 ] || { echo "FAIL: only $lines results"; exit 1; }
[ "$tracked" -ge 90 ] || { echo "FAIL: only $tracked of $lines frames tracking"; exit 1; }
echo PASS
