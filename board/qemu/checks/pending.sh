#!/usr/bin/env bash
# Lists, as "name: why", the emulated-board checks that have no code behind them yet: the host
# harness (run-tests.sh) reports them as PENDING, never as passed. Each waits for a part of facet;
# when that part is in the tree but its check is not written, it says so.
set -euo pipefail
root=${FACET_ROOT:?}
waiting() {  # NAME PATTERN WHAT: PATTERN is a git pathspec of the code the check needs
  if [ -n "$(git -C "$root" ls-files -- "$2" 2>/dev/null | head -n1)" ]; then
    echo "$1: $2 is in the tree now, but this check is not written yet"
  else
    echo "$1: waits for $3 (nothing matches $2 in the tree)"
  fi
}
