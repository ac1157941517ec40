#!/usr/bin/env bash
# The README's test command: install with test extras, lint, type-check, run the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip install --quiet --disable-pip-version-check -e ".[test,dask]"
python -m ruff check .
python -m ruff format --check .
python -m mypy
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
