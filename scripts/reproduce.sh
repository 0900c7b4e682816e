#!/usr/bin/env bash
# Fresh machine -> the main job: set up, then run the reproduction of the thesis' experiments.
# Extra arguments go to `teachable reproduce` (e.g. --quick for a short run, --jobs 1).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh sim
.venv/bin/teachable demo --out results/demo
.venv/bin/teachable reproduce --out results "$@"
echo "open results/REPORT.md"
