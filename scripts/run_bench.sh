#!/usr/bin/env bash
# Run every benchmark in bench/ in turn; each prints one table with its baseline.
set -euo pipefail
cd "$(dirname "$0")/.."
for b in bench/bench_*.py; do
  echo "===== $b"
  python "$b" "$@"
done
