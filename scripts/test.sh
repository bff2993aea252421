#!/usr/bin/env bash
# The project's test command: lint, type check, then the test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m ruff check optimo_rt tests benchmarks
python3 -m mypy
python3 -m pytest -q "$@"
