#!/usr/bin/env bash
# Set up the optional biorbd-casadi peer of benchmarks/bench_dynamics.py: .venv-peers/ at the repository
# root with benchmarks/peers/requirements-biorbd.txt (biorbd-casadi needs casadi 3.8.1, the project pins
# 3.8.2, hence a venv of its own). Same interpreter as the project's .venv (run `make setup` first). Not part
# of `make setup`.
#
# Idempotent: a stamp in .venv-peers holds a hash of the requirements, this script and the interpreter; when
# it matches, nothing is done. Quiet on success; on failure one line (details in build/setup/peers.log).
# Usage: benchmarks/peers/setup_biorbd.sh [--force]
set -uo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
VENV="$ROOT/.venv-peers"
REQ="$ROOT/benchmarks/peers/requirements-biorbd.txt"
STAMP="$VENV/.exo-peers-stamp"
LOG="$ROOT/build/setup/peers.log"

die() { echo "setup_biorbd: error: $*" >&2; exit 1; }
fail_step() { die "$1 failed ($(grep -v '^\s*$' "$LOG" | tail -n 1 | cut -c1-200); log: ${LOG#"$ROOT"/})"; }

[ -x "$ROOT/.venv/bin/python" ] || die "no project .venv: run 'make setup' first (the peer uses its Python)"
PY=$("$ROOT/.venv/bin/python" -c 'import sys; print(sys._base_executable)' 2>/dev/null) && [ -x "$PY" ] \
    || die "cannot find the base interpreter of .venv"
HASH=$({ cat "$REQ" "${BASH_SOURCE[0]}"; echo "$PY"; "$PY" -V; } 2>&1 | sha256sum | cut -c1-64)
if [ "${1:-}" != --force ] && [ -x "$VENV/bin/python" ] && [ "$(cat "$STAMP" 2>/dev/null)" = "$HASH" ]; then
    exit 0
fi

mkdir -p "$(dirname "$LOG")" || die "cannot create $(dirname "$LOG")"
: >"$LOG"
rm -rf "$VENV" || die "cannot remove $VENV"
{ echo "== venv: $PY"; "$PY" -m venv "$VENV"; } >>"$LOG" 2>&1 || fail_step "creating .venv-peers"
pip_i=("$VENV/bin/python" -m pip install --disable-pip-version-check --no-input --progress-bar off)
{ echo "== pip"; "${pip_i[@]}" "$(grep -E '^pip==' "$REQ")"; } >>"$LOG" 2>&1 || fail_step "installing pip"
{ echo "== requirements"; "${pip_i[@]}" --no-deps -r "$REQ"; } >>"$LOG" 2>&1 \
    || fail_step "pip install -r ${REQ#"$ROOT"/}"
check='import biorbd_casadi as b, casadi; print("biorbd-casadi", b.__version__, "casadi", casadi.__version__)'
{ echo "== check"; "$VENV/bin/python" -m pip check --disable-pip-version-check && "$VENV/bin/python" -c "$check"; } \
    >>"$LOG" 2>&1 || fail_step "the import check"
echo "$HASH" >"$STAMP"
echo "setup_biorbd: ready (.venv-peers: $(tail -n 1 "$LOG"))"
