#!/usr/bin/env bash
# `make test`: the whole suite, in two phases.
#   1. Every test that the wall clock does not drive, spread over the host's cores (pytest-xdist, at most 4
#      workers; COOP_TEST_WORKERS overrides the number). The tests of a module that shares a fixture or a host
#      resource stay on one worker (their xdist_group, conftest.py).
#   2. The `wallclock` tests (realtime graphs: the host's load is part of what they judge), one at a time, with
#      nothing else of the suite beside them.
# Arguments go to both phases. The exit code is the first failing phase's; a phase with no test selected
# (pytest's 5) is not a failure unless neither phase selected one.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
python -m pytest -n "${COOP_TEST_WORKERS:-auto}" --maxprocesses=4 --dist loadgroup -m "not wallclock" "$@"
parallel=$?
python -m pytest -p no:xdist -m wallclock "$@"
serial=$?
for rc in "$parallel" "$serial"; do
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 5 ]; then
    exit "$rc"
  fi
done
if [ "$parallel" -eq 5 ] && [ "$serial" -eq 5 ]; then
  exit 5
fi
exit 0
