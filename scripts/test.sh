#!/usr/bin/env bash
# The test step of `make test` (after `make setup`): pytest over the
# cross-package tests and the predictor package's tests, in the workspace
# environment. Extra arguments go to pytest; when one of them names a test
# file or directory under tests/ or ros2_ws/ (PATH or PATH::TEST), only the
# tests named run. pytest's exit code is passed on
# and written to build/pytest-exit-code; exit code 5 ("no tests collected"),
# and 0 without the JUnit report pytest writes when its session ends,
# are reported as failures.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT" || exit 1
mkdir -p build
rm -f build/pytest-exit-code build/pytest-report.xml
paths=(tests ros2_ws/src/exo_motion_predictor/test)
for arg in "$@"; do
    case "$arg" in
        tests*|ros2_ws/*) if [ -e "${arg%%::*}" ]; then paths=(); fi ;;
    esac
done
scripts/run.sh python -m pytest --junitxml=build/pytest-report.xml "$@" "${paths[@]}"
rc=$?
if [ "$rc" -eq 0 ] && ! [ -s build/pytest-report.xml ]; then
    # pytest writes the report when its session ends: a process ended without it (an _exit in a test's
    # process) reports nothing of the tests it did not run
    echo "test: error: pytest exited 0 without ending its session (no build/pytest-report.xml)" >&2
    rc=3
fi
echo "$rc" >build/pytest-exit-code
if [ "$rc" -eq 5 ]; then
    echo "test: error: pytest collected no tests (exit code 5); that counts as a failure" >&2
fi
exit "$rc"
