#!/usr/bin/env bash
# Fresh machine -> the test suite: set up (Python extras, the reproduction, Debian's chromium for
# the browser tests), then run pytest on the library's tests and the reproduction's
# (reproduction/tests; pyproject's testpaths). Extra arguments go to pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh sim,web,test,robot test
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
      || echo "warning: could not install Debian's chromium; browser tests will fail" >&2
  else
    echo "warning: chromium is missing (sudo apt-get install chromium); browser tests will fail" >&2
  fi
fi
exec .venv/bin/python -m pytest "$@"
