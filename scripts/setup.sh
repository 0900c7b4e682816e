#!/usr/bin/env bash
# Create .venv (if missing) and install teachable with the extras given as the first argument,
# and the thesis' reproduction (reproduction/, teachable-reproduction) with the extras given as
# the second, e.g.
#   scripts/setup.sh sim,web,test test
set -euo pipefail
cd "$(dirname "$0")/.."
extras="${1:-sim}"
reproduction_extras="${2:-}"
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[${extras}]" \
  -e "reproduction${reproduction_extras:+[${reproduction_extras}]}"
