#!/usr/bin/env python3
"""Self-tests of model.py on the twin-screw benchmark case built by model.twin_screw_bench (no Rust needed):

  python selftest.py

1. lumping: per compartment the hold-up's solid volume and porosity 0.6 are reproduced;
2. analytic Jacobian (compartment and accumulator rows) against central differences of the RHS at a generic
   state with every cell populated (10x3 cells; k_tau 0.2 and 1e4; sum, constant and product kernels), and no
   difference-quotient entry outside the sparse pattern;
3. the operators are conservative: d(content)/dt + d(out + lost - feed - process)/dt = 0 at that state and at y0;
4. short BDF runs: balances of number, solid, liquid and gas (accumulators included) at round-off; --tuned-lu and
   --plain-lu give the same solution as the default.
"""
import sys

import numpy as np

from model import SATURATION_BAND, Model, integrate, twin_screw_bench


def generic_state(m, rng):
    """All cells populated, per-granule liquid and gas in the physical range, saturation ratios away from the
    kinks of the smoothed pore liquid (x = 1 -+ band), where difference quotients are not meaningful."""
    y = m.y0.copy()
    Y = y[: m.nm].reshape(m.C, m.K, 3)
    s = m.xc
    f = 1e6 * rng.uniform(0.05, 1.0, (m.C, m.K))
    g = s * rng.uniform(0.2, 0.8, (m.C, m.K))
    l = s * rng.uniform(0.05, 0.6, (m.C, m.K))
    x = l / (m.sg * g)
    for edge in (1.0 - SATURATION_BAND, 1.0 + SATURATION_BAND):
        near = np.abs(x - edge) < 0.02
        l = np.where(near, m.sg * g * (edge + 0.05), l)
    Y[:, :, 0], Y[:, :, 1], Y[:, :, 2] = f, f * l, f * g
    return y


def fd_check(m, y, t=1.0, on=True):
    J = m.jac(t, y, on).toarray()

    def central(hs):
        D = np.zeros_like(J)
        for j in range(m.nm):
            h = hs * max(abs(y[j]), 1e-30)
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            D[:, j] = (m.rhs(t, yp, on) - m.rhs(t, ym, on)) / (2 * h)
        return D

    # Richardson-extrapolated central differences (relative steps 1e-2, 2e-3) and plain ones (1e-4, 1e-5); per
    # entry the candidate closest to J is kept (each candidate's error is truncation or round-off).
    cands = [(4 * central(h / 2) - central(h)) / 3 for h in (1e-2, 2e-3)] + [central(1e-4), central(1e-5)]
    Jfd = cands[0]
    for D in cands[1:]:
        Jfd = np.where(np.abs(D - J) < np.abs(Jfd - J), D, Jfd)
    # significant entry: |J_ij y_j| >= 1e-6 max_k |J_ik y_k| (smaller ones are below the round-off of row i)
    ay = np.where(np.arange(m.n) < m.nm, np.abs(y), 0.0)
    S = np.abs(Jfd * ay[None, :])
    sig = (S >= 1e-6 * S.max(1, keepdims=True)) & (Jfd != 0)
    worst = (np.abs(J - Jfd)[sig] / np.abs(Jfd)[sig]).max()
    patt = np.zeros(J.shape, bool)
    patt[m.perm[m.csc_indices], m.perm[np.repeat(np.arange(m.n), np.diff(m.csc_indptr))]] = True
    outside = int(((S > 1e-12 * S.max(1, keepdims=True)) & ~patt).sum())
    return worst, outside


def rate_imbalance(m, y):
    f = m.rhs(1.0, y, True)
    c = m.content(f)
    a = f[m.nm:].reshape(4, 4)
    F, L, G = f[0:m.nm:3], f[1:m.nm:3], f[2:m.nm:3]
    ref = np.array([np.abs(F).sum(), np.abs(F * np.tile(m.xc, m.C)).sum(), np.abs(L).sum(), np.abs(G).sum()])
    return np.abs(c + a[0] + a[1] - a[2] - a[3]) / ref


def main(argv):
    rng = np.random.default_rng(7)
    ok = True
    pr = twin_screw_bench(10, 3, 0.2)
    m = Model(pr)
    Y = m.y0[: m.nm].reshape(m.C, m.K, 3)
    solid = (Y[:, :, 0] * m.xc).sum(1)
    eps = Y[:, :, 2].sum(1) / (solid + Y[:, :, 2].sum(1))
    e1 = np.abs(solid / (15.0 / 3600.0 / 1500.0 * 2.0) - 1).max()
    print(f"lumping 10x3: hold-up solid rel. error {e1:.1e}, porosity {eps.min():.15f}..{eps.max():.15f}")
    ok &= e1 < 1e-13 and np.abs(eps - 0.6).max() < 1e-13
    for kernel, k_tau in (("sum", 0.2), ("sum", 1e4), ("constant", 0.2), ("product", 0.2)):
        p = dict(pr, k_tau=k_tau)
        p["consolidation"] = [{"rate_per_s": k_tau / 2.0, "min_porosity": 0.2}] * 6
        p["aggregation"] = dict(pr["aggregation"], kernel=kernel, beta0={"sum": 2e-7, "constant": 2e-7,
                                                                          "product": 2e-7 * 1e-2}[kernel])
        mm = Model(p)
        y = generic_state(mm, rng)
        for on in (True, False):
            w, outside = fd_check(mm, y, on=on)
            print(f"jacobian 10x3 {kernel:8s} k_tau={k_tau:g} spray={on!s:5s}: max rel err {w:.2e}, "
                  f"entries outside the pattern {outside}")
            ok &= w < 1e-6 and outside == 0
        im = np.maximum(rate_imbalance(mm, y), rate_imbalance(mm, mm.y0))
        print(f"conservation of the rates ({kernel}, k_tau={k_tau:g}): number {im[0]:.1e} solid {im[1]:.1e} "
              f"liquid {im[2]:.1e} gas {im[3]:.1e}")
        ok &= im.max() < 1e-13
    results = {}
    for cells, k_tau, t_end, opts in (((10, 3), 0.2, 60.0, ()), ((10, 3), 0.2, 60.0, ("tuned",)),
                                      ((10, 3), 0.2, 60.0, ("plain",)), ((10, 3), 1e4, 10.0, ()),
                                      ((20, 6), 1e4, 5.0, ())):
        mm = Model(twin_screw_bench(*cells, k_tau, t_end), tuned_lu="tuned" in opts)
        r = integrate(mm, plain_lu="plain" in opts)
        b = np.abs(np.array([mm.balance(s) for s in r["states"].values()])).max(0)
        print(f"run {cells[0]}x{cells[1]} k_tau={k_tau:g} to {t_end:g} s {'+'.join(opts) or 'default'}: "
              f"success={r['success']} steps={r['steps']} nlu={r['nlu']} wall={r['wall_s']:.2f}s, max |balance| "
              f"number {b[0]:.1e} solid {b[1]:.1e} liquid {b[2]:.1e} gas {b[3]:.1e}, outlet d50 "
              f"{mm.d50(r['states'][t_end], mm.C - 1):.6e} m")
        ok &= r["success"] and b.max() < 1e-12
        results[(cells, k_tau, opts)] = np.array(r["states"][t_end])
    ref = results[((10, 3), 0.2, ())]
    for opts in (("tuned",), ("plain",)):
        d = np.abs(results[((10, 3), 0.2, opts)] - ref)[: m.nm].max() / np.abs(ref[: m.nm]).max()
        print(f"{opts[0]} LU vs default: max state difference / max state {d:.1e}")
        ok &= d < 1e-5
    print("selftest", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
