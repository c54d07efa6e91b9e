#!/usr/bin/env bash
# SciPy baseline of the PBM solver benchmark: integrates a problem written by granflow (format
# granflow-pbm-problem/1) with scipy.integrate.solve_ivp(method="BDF") and an analytic sparse Jacobian
# (scripts/pbm_scipy/model.py, an independent implementation of the same discretisation) and writes
# granflow-pbm-scipy-result/1.
#
# Usage: scripts/bench-pbm-scipy.sh PROBLEM.json RESULT.json [--check-only]
#
# The venv lives in ${GRANFLOW_VENV:-$HOME/.cache/granflow/venv-scipy} (created on first use, numpy and scipy
# installed with pip). If python3, venv or pip is unavailable the script prints one line `skipped: <reason>` to
# stderr and exits with 3 (the Rust caller treats 3 as "skip with reason"). Other exit codes are model.py's:
# 0 ok, 1 RHS check mismatch or integration failure, 2 usage.
#
# Status: work in progress, not called by any granflow command. model.py implements the right-hand side as it was
# before the solver robustness changes (the mechanisms now see each cell's effective content, the consolidation
# rate caps the pore volume at porosity 0.95); it must be aligned and pass `--check-only` against a problem file
# written by granflow before any timing is meaningful. On the old formulation it did not finish the
# 6 × 40 × 12 twin-screw problem in 25 minutes (step ~1e-4 s, Newton failures in nearly empty cells).
set -uo pipefail

if [[ $# -lt 2 ]]; then
    sed -n '2,12p' "$0" >&2
    exit 2
fi
PROBLEM="$1"
RESULT="$2"
shift 2
HERE="$(cd "$(dirname "$0")" && pwd)"
VENV="${GRANFLOW_VENV:-$HOME/.cache/granflow/venv-scipy}"

skip() {
    echo "skipped: $*" >&2
    exit 3
}

command -v python3 >/dev/null 2>&1 || skip "python3 not found"
if [[ ! -x "$VENV/bin/python" ]] || ! "$VENV/bin/python" -m pip --version >/dev/null 2>&1; then
    rm -rf "$VENV"
    mkdir -p "$(dirname "$VENV")" || skip "cannot create $(dirname "$VENV")"
    if ! python3 -m venv "$VENV" >/dev/null 2>&1; then
        rm -rf "$VENV"
        skip "python3 -m venv failed (python3-venv not installed?)"
    fi
fi
if ! "$VENV/bin/python" -c 'import numpy, scipy' >/dev/null 2>&1; then
    "$VENV/bin/python" -m pip install -q numpy scipy >/dev/null 2>&1 ||
        skip "pip install numpy scipy failed (no network or index?)"
    "$VENV/bin/python" -c 'import numpy, scipy' >/dev/null 2>&1 || skip "numpy/scipy not importable after pip install"
fi

exec "$VENV/bin/python" "$HERE/pbm_scipy/model.py" "$PROBLEM" "$RESULT" "$@"
