#!/usr/bin/env bash
# SciPy baseline of the PBM solver benchmark: scripts/pbm_scipy/model.py, an independent numpy implementation of
# granflow's current discretisation, builds the twin-screw benchmark case itself (src/pbm/cases.rs
# twin_screw_bench: 6 compartments, sum-kernel aggregation, consolidation k·τ, spray, 60 s, rtol 1e-6, atol 1e-10),
# integrates it with scipy.integrate.solve_ivp(method="BDF") and an analytic sparse Jacobian, and writes a JSON
# result (granflow-pbm-scipy-result/2: wall_s, steps, nfev, njev, nlu, success, outlet_d50_m, balance, ...).
#
# Usage: scripts/bench-pbm-scipy.sh --case twin_screw_bench --cells 40x12 [--k-tau 0.2] [--max-wall-s S]
#                                   [--progress-s S] [--t-end T] [--tuned-lu] [--plain-lu] RESULT.json
#
# The venv lives in ${GRANFLOW_VENV:-$HOME/.cache/granflow/venv-scipy} (created on first use, numpy and scipy
# installed with pip). If python3, venv or pip is unavailable the script prints one line `skipped: <reason>` to
# stderr and exits with 3 (the Rust caller treats 3 as "skip with reason"). Other exit codes are model.py's:
# 0 ok, 1 integration failed or stopped at the wall-clock limit, 2 usage. Without --max-wall-s the limit is
# ${GRANFLOW_SCIPY_MAX_WALL_S:-1200} s of integration.
#
# Status: aligned with the current formulation; scripts/pbm_scipy/selftest.py checks the Jacobian against finite
# differences and the conservation balances (not a comparison with granflow's RHS values: no Rust problem file).
set -uo pipefail

if [[ $# -lt 1 ]]; then
    sed -n '8,9p' "$0" >&2
    exit 2
fi
HERE="$(cd "$(dirname "$0")" && pwd)"
VENV="${GRANFLOW_VENV:-$HOME/.cache/granflow/venv-scipy}"
export GRANFLOW_SCIPY_MAX_WALL_S="${GRANFLOW_SCIPY_MAX_WALL_S:-1200}"

skip() {
    echo "skipped: $*" >&2
    exit 3
}

command -v python3 >/dev/null 2>&1 || skip "python3 not found"
if [[ ! -x "$VENV/bin/python" ]] || ! "$VENV/bin/python" -m pip --version >/dev/null 2>&1; then
    rm -rf "$VENV"
    mkdir -p "$(dirname "$VENV")" 2>/dev/null || skip "cannot create $(dirname "$VENV")"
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

exec "$VENV/bin/python" "$HERE/pbm_scipy/model.py" "$@"
