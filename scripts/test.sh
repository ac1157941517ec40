#!/usr/bin/env bash
# The README's test command: install with test extras, lint, type-check, run the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip install --quiet --disable-pip-version-check -e ".[test,dask]"
python -m ruff check .
python -m ruff format --check .
# numba's kernels compiled into their cache while mypy runs (tests/warm_kernels.py: on a clean
# clone a minute of CPU, which mypy's one core leaves the other core for), so that the tests
# start with them compiled; and the package's bytecode first (this environment sets
# PYTHONDONTWRITEBYTECODE, so each fresh process of the suite, the CLI's and the pools',
# compiled every module it imports again: 0.3 s of CPU each). A compile step only: it runs no
# test, and if it fails the tests that call the kernel report the error.
warm_log=$(mktemp)
{ python -m compileall -q g4 machine_sim && exec python tests/warm_kernels.py cut; } >"$warm_log" 2>&1 &
warm_cut=$!
python tests/warm_kernels.py machine --more >>"$warm_log" 2>&1 &
warm_machine=$!
trap 'kill "$warm_cut" "$warm_machine" 2>/dev/null || true; rm -f "$warm_log"' EXIT
python -m mypy
wait "$warm_cut" || echo "warming the numba kernels failed (the tests report it): $(tail -n 3 "$warm_log")" >&2
wait "$warm_machine" || echo "warming the numba kernels failed (the tests report it): $(tail -n 3 "$warm_log")" >&2
trap 'rm -f "$warm_log"' EXIT  # both have ended: nothing left to stop
set +e
# Both cores: worksteal balances the long servo tests across the workers.
python -m pytest -n 2 --dist worksteal "$@"
status=$?
set -e
if [ "$status" -eq 5 ]; then
  echo "pytest collected no tests: failing (exit 5 is not a pass)" >&2
  exit 1
fi
exit "$status"
