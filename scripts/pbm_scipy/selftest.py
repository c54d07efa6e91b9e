#!/usr/bin/env python3
"""Self-tests of model.py on synthetic problems (no Rust needed):

  python selftest.py [--write DIR]

1. analytic Jacobian vs central finite differences of the RHS with the porosity levers frozen (the documented
   omission) -- and, for information, vs the full RHS;
2. conservation of solid, liquid and gas (and number = -events) by the aggregation operator, lost part included;
3. a short BDF integration of a small problem.
"""
import json
import sys
import time

import numpy as np

from model import Model, integrate


def make_problem(n_comp=2, n_size=8, n_por=3, kernel="sum", spray=True, cons=True, seed=1, t_end=20.0,
                 vmin=1e-12, ratio=2.0, realistic=False):
    """realistic: granflow's default-like grid (v_min 1e-14 m3, ratio sqrt 2, porosity bins of 0.05 from 0.15),
    populated first 10 size classes, kernel scaled to an aggregation time of a few residence times."""
    rng = np.random.default_rng(seed)
    edges = np.concatenate([[0.0], vmin * ratio ** np.arange(n_size)])
    piv = 0.5 * (edges[1:] + edges[:-1])
    xv = piv[-1] ** 2 / piv[-2]
    pe = np.linspace(0.15, 0.15 + 0.05 * n_por, n_por + 1) if realistic else np.linspace(0.15, 0.6, n_por + 1)
    pm = 0.5 * (pe[1:] + pe[:-1])
    sg = 0.5
    K = n_size * n_por

    def lumped(nums):
        y = np.zeros((K, 3))
        for k in range(K):
            i, p = divmod(k, n_por)
            f = nums[k]
            s = piv[i]
            l = 0.3 * s * rng.uniform(0.2, 2.0)
            eps = pm[p] + rng.uniform(-0.3, 0.3) * (pe[1] - pe[0])
            P = s * eps / (1 - eps)
            g = P / (1 + sg) if l * (1 + sg) >= sg * P else max(P - l, 0.0)
            y[k] = [f, f * l, f * g]
        return y.ravel()

    n0 = np.zeros(K)
    nfill = min(K, n_por * (10 if realistic else 3))
    n0[:nfill] = rng.uniform(0.5, 1.5, nfill) * 1e6
    y0c = lumped(n0)
    feed = lumped(np.where(np.arange(K) < n_por * 2, 1e5, 0.0))
    y0 = np.concatenate([y0c] + [0.3 * y0c] * (n_comp - 1))
    tot_s = float((n0 * np.repeat(piv, n_por)).sum())
    beta0 = 1.0 / (n0.sum() * 5.0)
    vref = piv[2]
    if realistic:
        vref = float((n0 * np.repeat(piv, n_por)).sum() / n0.sum())
        beta0 = 0.05 / n0.sum()
    pr = {
        "format": "granflow-pbm-problem/1",
        "n_comp": n_comp, "n_size": n_size, "n_porosity": n_por,
        "edges_m3": edges.tolist(), "pivots_m3": piv.tolist(), "virtual_pivot_m3": xv,
        "porosity_edges": pe.tolist(), "porosity_mid": pm.tolist(), "pore_saturation": sg,
        "residence_time_s": [5.0 + c for c in range(n_comp)],
        "feed": feed.tolist(), "y0": y0.tolist(),
        "aggregation": None if kernel is None else {
            "kernel": kernel, "beta0": beta0, "reference_volume_m3": vref,
            "factor": [1.0 + 0.5 * c for c in range(n_comp)]},
        "consolidation": [{"rate_per_s": 0.05, "min_porosity": 0.2} if cons else None for _ in range(n_comp)],
        "spray": {"compartment": 0, "start_s": 2.0, "end_s": 12.0, "rate_m3_s": 0.05 * tot_s} if spray else None,
        "output_times_s": list(np.linspace(t_end / 4, t_end, 4)),
        "rtol": 1e-6,
        "atol": (1e-8 * np.abs(y0).reshape(-1, 3).max(0)[None, :].repeat(n_comp * K, 0).ravel() + 1e-30).tolist(),
        "checks": [],
    }
    return pr


def perturb(m, y, rng):
    """A generic state: all cells populated (so the derivative of every entry is exercised)."""
    Y = y.reshape(m.C, m.K, 3).copy()
    sc = np.abs(Y).reshape(-1, 3).max(0)
    s = m.xc
    f = sc[0] * rng.uniform(0.05, 1.0, (m.C, m.K))
    l = s * rng.uniform(0.05, 0.6, (m.C, m.K))
    g = s * rng.uniform(0.2, 0.8, (m.C, m.K))
    Y[:, :, 0], Y[:, :, 1], Y[:, :, 2] = f, f * l, f * g
    return Y.ravel()


def fd_check(m, y, t, on, freeze=True):
    F, L, G = (y.reshape(m.C, m.K, 3)[:, :, q] for q in range(3))
    lev = m.levers(*m.per_particle(F, L, G)) if (m.agg and freeze) else None
    J = m.jac(t, y, on, lev=lev if freeze else None).toarray()
    # central differences, Richardson-extrapolated (D(h/2)*4 - D(h))/3 for relative steps h = 1e-2 and 2e-3, and
    # plain with h = 1e-4, 1e-5 (states near a kink, e.g. the edge of the saturation blend); per entry the candidate closest to J is kept (each candidate's own error is truncation
    # or round-off, so the best one bounds J's error).
    def central(hs):
        D = np.zeros_like(J)
        for j in range(m.n):
            h = hs * max(abs(y[j]), 1e-30)
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            D[:, j] = (m.rhs_parts(t, yp, on, lev=lev)[0] - m.rhs_parts(t, ym, on, lev=lev)[0]) / (2 * h)
        return D

    cands = [(4 * central(h / 2) - central(h)) / 3 for h in (1e-2, 2e-3)] + [central(1e-4), central(1e-5)]
    Jfd = cands[0]
    for D in cands[1:]:
        Jfd = np.where(np.abs(D - J) < np.abs(Jfd - J), D, Jfd)
    worst = 0.0
    nz_outside = 0
    patt = m.jac(t, y, on, lev=lev).toarray() != 0
    # significant entry: |J_ij y_j| >= 1e-6 max_k |J_ik y_k| (it matters to a Newton step in row i; much smaller
    # entries are below the round-off floor of the differences of row i)
    S = np.abs(Jfd * y[None, :])
    sig = (S >= 1e-6 * S.max(1, keepdims=True)) & (Jfd != 0)
    rel = np.abs(J - Jfd)[sig] / np.abs(Jfd)[sig]
    worst = rel.max()
    # FD entries the sparse pattern does not hold
    nz_outside = int(((np.abs(Jfd) > 1e-9 * np.abs(Jfd).max()) & ~patt).sum())
    return worst, nz_outside


def conservation(m, y):
    """Aggregation-only rates: totals of solid, liquid, gas (+ lost) must vanish; number = -events - lost."""
    m2 = Model.__new__(Model)
    m2.__dict__.update(m.__dict__)
    m2.cons = [None] * m.C
    m2.spray = None
    m2.series = False
    f, _, lost = m2.rhs_parts(0.0, y, False, want_lost=True)
    d = f.reshape(m.C, m.K, 3)
    Y = y.reshape(m.C, m.K, 3)
    out = []
    for c in range(m.C):
        hb = m.factor[c] * m.hb
        ev = (hb * Y[c, m.k1, 0] * Y[c, m.k2, 0]).sum()
        lp1, lp2, lhb, _ = m.lost_pairs
        ev += (m.factor[c] * lhb * Y[c, lp1, 0] * Y[c, lp2, 0]).sum()
        sol = (d[c, :, 0] * m.xc).sum() + lost[c, 1]
        liq = d[c, :, 1].sum() + lost[c, 2]
        gas = d[c, :, 2].sum() + lost[c, 3]
        num = d[c, :, 0].sum() + lost[c, 0] + ev
        scale = [np.abs(d[c, :, 0] * m.xc).sum(), np.abs(d[c, :, 1]).sum(), np.abs(d[c, :, 2]).sum(),
                 np.abs(d[c, :, 0]).sum()]
        out.append([abs(v) / s for v, s in zip([sol, liq, gas, num], scale)])
        out[-1].append(lost[c, 1] / scale[0])
    return np.array(out)


def main(argv):
    rng = np.random.default_rng(7)
    ok = True
    for kernel in ("constant", "sum", "product"):
        pr = make_problem(kernel=kernel, n_size=6, n_por=3)
        m = Model(pr)
        y = perturb(m, np.asarray(pr["y0"]), rng)
        for on in (False, True):
            w, outside = fd_check(m, y, 5.0, on)
            wf, _ = fd_check(m, y, 5.0, on, freeze=False)
            print(f"jacobian {kernel:8s} spray={on!s:5s}: max rel err (levers frozen) {w:.2e}, "
                  f"FD entries outside pattern {outside}; vs full RHS (lever sensitivity included) {wf:.2e}")
            ok &= w < 1e-6 and outside == 0
        cv = conservation(m, y)
        print(f"conservation {kernel:8s}: max rel imbalance solid {cv[:, 0].max():.1e} liquid {cv[:, 1].max():.1e} "
              f"gas {cv[:, 2].max():.1e} number {cv[:, 3].max():.1e} (lost solid share {cv[:, 4].max():.2e})")
        ok &= cv[:, :4].max() < 1e-12
    # option --lever-jacobian: F columns against central differences of the full RHS (levers not frozen)
    pr = make_problem(kernel="sum", n_size=6, n_por=3)
    m = Model(pr, lever_jacobian=True)
    y = perturb(m, np.asarray(pr["y0"]), rng)
    J = m.jac(5.0, y, True).toarray()
    worst = np.inf
    for hs in (1e-4, 1e-5, 1e-6):
        D = np.zeros((m.n, m.C * m.K))
        for n_, j in enumerate(range(0, m.n, 3)):
            h = hs * abs(y[j])
            yp, ym = y.copy(), y.copy()
            yp[j] += h
            ym[j] -= h
            D[:, n_] = (m.rhs(5.0, yp, True) - m.rhs(5.0, ym, True)) / (2 * h)
        S = np.abs(D) * np.abs(y[0::3])[None, :]
        sig = (S >= 1e-6 * S.max(1, keepdims=True)) & (D != 0)
        worst = min(worst, (np.abs(J[:, 0::3] - D)[sig] / np.abs(D)[sig]).max())
    print(f"jacobian --lever-jacobian, F columns vs full RHS: max rel err {worst:.2e}")
    ok &= worst < 1e-4
    # a larger grid, S_g = 0 (no pore liquid), all cells populated
    pr = make_problem(kernel="sum", n_size=10, n_por=4, n_comp=3)
    pr["pore_saturation"] = 0.0
    m = Model(pr)
    w, outside = fd_check(m, perturb(m, np.asarray(pr["y0"]), rng), 5.0, True)
    print(f"jacobian 3x10x4, S_g=0: max rel err (levers frozen) {w:.2e}, outside pattern {outside}")
    ok &= w < 1e-6 and outside == 0
    # (At states with exactly empty cells, e.g. y0, the RHS is not differentiable -- births are deposited only
    # for B > 0 and the split side flips -- so central differences are not a meaningful reference there.)
    pr = make_problem(kernel="sum")
    m = Model(pr)
    # option --tuned-lu: same Jacobian, permuted to quantity-major order; same integration
    mt = Model(pr, tuned_lu=True)
    y = perturb(m, np.asarray(pr["y0"]), rng)
    p = mt.perm
    d = np.abs(m.jac(5.0, y, True).toarray()[p][:, p] - mt.jac(5.0, y, True).toarray()).max()
    rt = integrate(mt, pr)
    print(f"--tuned-lu: permuted Jacobian max diff {d:.1e}, steps {rt['steps']}")
    ok &= d == 0.0
    # integration
    clock = time.perf_counter()
    res = integrate(m, pr)
    dst = np.abs(np.array(res["states"]) - np.array(rt["states"])).max() / np.abs(np.array(res["states"])).max()
    print(f"--tuned-lu vs default: max state difference / max state {dst:.1e}")
    ok &= dst < 1e-6
    print(f"integration small: success={res['success']} wall={res['wall_time_s']:.3f}s steps={res['steps']} "
          f"nfev={res['nfev']} njev={res['njev']} nlu={res['nlu']} ({time.perf_counter() - clock:.2f}s total)")
    if "--write" in argv:
        d = argv[argv.index("--write") + 1]
        for name, kw in (("small", {}), ("medium", dict(n_comp=6, n_size=20, n_por=6, t_end=60.0)),
                         ("large", dict(n_comp=6, n_size=40, n_por=12, t_end=60.0)),
                         ("real_small", dict(n_comp=2, n_size=8, n_por=3, t_end=60.0, realistic=True, vmin=1e-14,
                                             ratio=2 ** 0.5)),
                         ("real_large", dict(n_comp=6, n_size=40, n_por=12, t_end=60.0, realistic=True, vmin=1e-14,
                                             ratio=2 ** 0.5))):
            p = make_problem(**kw)
            mm = Model(p)
            ys = [np.asarray(p["y0"]), perturb(mm, np.asarray(p["y0"]), rng)]
            p["checks"] = [{"t": 5.0, "y": yy.tolist(), "f": mm.rhs(5.0, yy).tolist()} for yy in ys]
            with open(f"{d}/synthetic_{name}.json", "w") as fh:
                json.dump(p, fh)
    print("selftest", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
