#!/usr/bin/env bash
# Run every benchmark in bench/ in turn; each prints one table with its baseline and writes
# bench/results/<bench>.json. Then docs/benchmarks.md is regenerated from those files.
set -euo pipefail
cd "$(dirname "$0")/.."
for b in bench/bench_*.py; do
  echo "===== $b"
  python "$b" "$@"
done
python scripts/gen_benchmarks.py
