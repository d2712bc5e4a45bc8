#!/usr/bin/env bash
# Set up (if needed), lint with ruff, run the test suite (arguments go to both pytest runs below).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The browser tests of the 3-D view drive Debian's chromium (headless) with Playwright.
if [ ! -x /usr/bin/chromium ] && command -v apt-get >/dev/null; then
  echo "test: installing Debian's chromium for the browser tests" >&2
  apt-get update -qq && apt-get install -y -qq chromium >/dev/null
fi
.venv/bin/ruff check .
# Two pytest runs make the whole suite: first the tests that compute, on COOPKIN_TEST_WORKERS
# workers (default 2; pytest-xdist, one test file per worker at a time); then, alone, the tests that
# run simulated UR controllers on the wall clock (marked realtime), whose cycles must not wait for a
# CPU. Exit 5 (no test selected) of one run is fine if the other ran tests.
rc_other=0
.venv/bin/python -m pytest -m "not realtime" -n "${COOPKIN_TEST_WORKERS:-2}" --dist loadfile "$@" || rc_other=$?
rc_realtime=0
.venv/bin/python -m pytest -m realtime "$@" || rc_realtime=$?
if [ "$rc_other" = 5 ] && [ "$rc_realtime" = 5 ]; then exit 5; fi
for rc in "$rc_other" "$rc_realtime"; do
  if [ "$rc" != 0 ] && [ "$rc" != 5 ]; then exit "$rc"; fi
done
