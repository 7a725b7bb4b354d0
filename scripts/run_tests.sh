#!/usr/bin/env bash
# The whole pytest suite: lint (tests/test_lint.py), unit, node-over-DDS and end-to-end tests.
# Needs scripts/activate.sh. Extra arguments go to pytest. "No tests collected" is a failure.
set -uo pipefail
cd "$(dirname "$0")/.."
echo "[test] pytest"
python -m pytest "$@"
rc=$?
if [ "$rc" -eq 5 ]; then echo "[test] pytest collected no tests: failing"; exit 1; fi
exit "$rc"
