#!/usr/bin/env bash
# Fresh machine -> the main job: set up (the library and the reproduction, reproduction/), then
# reproduce the thesis' experiments: 50 seeds for the 2-D experiments, 6-28 for the others (each
# config's `seeds`); about 35 minutes on 2 cores after the install. The web extra makes
# `teachable serve` work in the same .venv.
# Arguments go to `teachable reproduce`, e.g. --quick (a few seeds each, about three minutes) or
# --jobs 1.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh sim,plots,web baselines
.venv/bin/teachable demo --out results/demo
.venv/bin/teachable reproduce --out results "$@"
echo "report: results/REPORT.md (figures: results/demo/ and results/<experiment>/)"
