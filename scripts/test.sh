#!/usr/bin/env bash
# The project's test command: lint, type check, then the test suite (everyday: the tests marked slow
# are left out; --all runs them too, as CI does).
set -euo pipefail
cd "$(dirname "$0")/.."
marks=()
if [ "${1:-}" = "--all" ]; then
  shift
  marks=(-m "")
fi
python3 -m ruff check optimo_rt tests benchmarks
python3 -m mypy
python3 -m pytest -q "${marks[@]}" "$@"
