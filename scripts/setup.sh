#!/usr/bin/env bash
# Create .venv (if missing) and install teachable with the extras given as arguments, e.g.
#   scripts/setup.sh sim,web,test
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-sim}"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[${extras}]"
