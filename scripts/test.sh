#!/usr/bin/env bash
# The test step of `make test` (after `make setup`): pytest over the
# cross-package tests and the predictor package's tests, in the workspace
# environment. Extra arguments go to pytest. pytest's exit code is passed on
# and written to build/pytest-exit-code; exit code 5 ("no tests collected")
# is reported as a failure.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT" || exit 1
mkdir -p build
rm -f build/pytest-exit-code
scripts/run.sh python -m pytest "$@" tests ros2_ws/src/exo_motion_predictor/test
rc=$?
echo "$rc" >build/pytest-exit-code
if [ "$rc" -eq 5 ]; then
    echo "test: error: pytest collected no tests (exit code 5); that counts as a failure" >&2
fi
exit "$rc"
