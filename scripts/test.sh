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
# Two pytest runs side by side make the whole suite: the tests that run simulated UR controllers on
# the wall clock (marked realtime), one at a time at normal priority; all the others on
# COOPKIN_TEST_WORKERS workers (default 2; pytest-xdist, one test file per worker at a time) at the
# lowest priority, so that no controller cycle waits for a CPU-bound test. The second run's output
# follows the first's. Exit 5 (no test selected) of one run is fine if the other ran tests.
other_log=$(mktemp)
trap 'rm -f "$other_log"' EXIT
nice -n 19 .venv/bin/python -m pytest -m "not realtime" -n "${COOPKIN_TEST_WORKERS:-2}" --dist loadfile "$@" \
  >"$other_log" 2>&1 &
other_pid=$!
rc_realtime=0
.venv/bin/python -m pytest -m realtime "$@" || rc_realtime=$?
rc_other=0
wait "$other_pid" || rc_other=$?
echo "test: the other tests (run alongside, on ${COOPKIN_TEST_WORKERS:-2} workers):"
cat "$other_log"
if [ "$rc_realtime" = 5 ] && [ "$rc_other" = 5 ]; then exit 5; fi
for rc in "$rc_realtime" "$rc_other"; do
  if [ "$rc" != 0 ] && [ "$rc" != 5 ]; then exit "$rc"; fi
done
