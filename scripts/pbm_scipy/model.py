#!/usr/bin/env python3
"""Independent SciPy baseline of granflow's discretised 2-D PBM (size x porosity, lumped liquid and gas).

Written from model.md (§2.1-2.2, §3.3-3.4, §7.4) and the module docs of granflow's src/pbm/{cases,config,grid,
initial,aggregation,split,problem,sources,invariants,output}.rs; the Rust code was consulted only for details (end
cells, empty-cell fallbacks, clamps, quadrature). It follows the current formulation (fixed-map porosity lever,
lost solid below the first pivot, effective content, two-sided consolidation with smoothed pore liquid) and builds
the twin-screw solver benchmark case itself. RHS and analytic sparse Jacobian are vectorised with numpy and
integrated by scipy.integrate.solve_ivp(method=BDF subclass, jac -> scipy.sparse.csc_matrix).

Usage:  python model.py --case twin_screw_bench --cells NSxNP [--k-tau K] RESULT.json
Options: --t-end T, --max-wall-s S (or GRANFLOW_SCIPY_MAX_WALL_S: stop after S s, success=false), --progress-s S
(or GRANFLOW_SCIPY_PROGRESS_S), --tuned-lu (quantity-major state, splu NATURAL), --plain-lu (one splu of the
whole matrix, accumulators included), --states (store them). Exit 0 ok, 1 failed or stopped, 2 usage.

State: (c*K + k)*3 + q for compartment c, cell k = size*n_por + por, q = number F, lumped liquid L, lumped gas G;
then granflow's 16 accumulators kind*4 + q (kind OUT, LOST, FEED, PROCESS; q number, solid, liquid, gas).
Aggregation (sum kernel x compartment factor, pairs a <= b, e = (1 - delta/2) beta F_a F_b) sees the effective
content F+ = max(F, 0), L and G clamped to [0, 19 F+ x_i] (porosity cap 0.95); the newborn's porosity lever is a
fixed map of the pair (parents' pivot pore volumes x e_p/(1 - e_p) at the bins' mid porosity, shared between the
two mid-points around the newborn's porosity). Cell average split (Kumar et al. 2006): n_i = (V - x_n B)/(x_i -
x_n) clamped to [0, B], liquid and gas by the solid share; beyond the last pivot (virtual pivot) lost; no lower
neighbour: the number stays, V - x_0 B is lost solid. Consolidation (raw state, two-sided): r = k F (s +
max(pbar, 0))(pbar - eps' s), k = c(1 - eps_min)/(s sigma), pbar = 19 s m((l_int + G)/(19 s F)) (smooth cap),
l_int = S_g G m(L/(S_g G)), m the C1-smoothed min(., 1) over +-0.1, sigma = 1 + S_g w (smoothstep); drift p -> p-1 at
c max(0, e_{p-1/2} - eps_min)/de_p. Spray Q F+_k x_k / sum F+ x (raw state), series transport, constant feed.

Jacobian: analytic and exact for this formulation, the aggregation part at the effective content (granflow's
positive-side derivative); accumulator rows OUT and PROCESS analytic, LOST from the invariants (-(column sums) +
PROCESS), so Newton keeps content + out + lost - feed - process constant to round-off. Tolerances as granflow's
invariants.rs (atol_F = atol x number scale, liquid/gas atol_F x pivot volume, accumulators atol = inf: not in the
error norm). Outlet d10/d50/d90: output.rs, envelope-volume-weighted quantile of the envelope diameter, last
compartment (pore volume per granule capped at 19 x, items of weight <= 1e-9 x total dropped).
Checked by selftest.py (Jacobian vs finite differences, conservation); not compared with granflow's RHS values.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.integrate import BDF, solve_ivp
from scipy.sparse.linalg import splu

SATURATION_BAND = 0.1
POROSITY_CAP = 0.95
N_ACC = 16
OUT, LOST, FEED, PROC = 0, 1, 2, 3
GL_X = (0.1834346424956498, 0.525532409916329, 0.7966664774136267, 0.9602898564975363)
GL_W = (0.362683783378362, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763)


# ------------------------------------------------------------------------------------------------ case builder
def powi(a, b):
    """LLVM's __powidf2 (Rust f64::powi): repeated squaring."""
    r = 1.0
    while True:
        if b & 1:
            r *= a
        b //= 2
        if b == 0:
            return r
        a *= a


def gas_for_porosity(s, l, eps, sg):
    p = s * eps / (1.0 - eps)
    return p / (1.0 + sg) if l * (1.0 + sg) >= sg * p else max(p - l, 0.0)


def lump_lognormal(edges, piv, pe, solid, d50, gsd, eps, liquid_ratio, sg):
    """granflow's initial.rs: 8-point Gauss-Legendre in ln v per size cell, scaled to the solid volume, lever rule
    onto the pivots, one porosity bin; returns (K, 3)."""
    mu = 3.0 * math.log(d50) + math.log(math.pi / 6.0)
    sd = 3.0 * math.log(gsd)
    pdf = lambda u: math.exp(-((u - mu) * (u - mu)) / (2.0 * sd * sd)) / (sd * math.sqrt(2.0 * math.pi))
    cells = []
    for a, b in zip(edges[:-1], edges[1:]):
        lo = math.log(a) if a > 0.0 else min(mu - 12.0 * sd, math.log(b) - 1.0)
        hi = math.log(b)
        m, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
        s0 = s1 = 0.0
        for k in range(4):
            for sign in (-1.0, 1.0):
                u = m + sign * r * GL_X[k]
                p = pdf(u)
                s0 += GL_W[k] * p
                s1 += GL_W[k] * (p * math.exp(u))
        cells.append((s0 * r, s1 * r))
    tot = 0.0
    for c in cells:
        tot += c[1]
    scale = solid / tot if tot > 0.0 else 0.0
    cells = [(c0 * scale, c1 * scale) for c0, c1 in cells]
    n = len(piv)
    at = [0.0] * n
    for i, (b, v) in enumerate(cells):
        if b <= 0.0:
            continue
        vbar = v / b
        j = (i + 1 if i + 1 < n else None) if vbar >= piv[i] else (i - 1 if i > 0 else None)
        if j is None:
            at[i] += b
        else:
            lam = min(max((vbar - piv[j]) / (piv[i] - piv[j]), 0.0), 1.0)
            at[i] += b * lam
            at[j] += b * (1.0 - lam)
    npor = len(pe) - 1
    pbin = min(max(int(np.searchsorted(pe, eps, side="right")) - 1, 0), npor - 1)
    gas_ratio = gas_for_porosity(1.0, liquid_ratio, eps, sg)
    out = np.zeros((n * npor, 3))
    for i in range(n):
        s = at[i] * piv[i]
        out[i * npor + pbin] += [at[i], liquid_ratio * s, gas_ratio * s]
    return out


def twin_screw_bench(n_size, n_por, k_tau=0.2, t_end=60.0):
    """granflow's cases.rs twin_screw_bench with config.rs defaults (S_g 0.5, rho_s 1500, rtol 1e-6, atol 1e-10)."""
    tau, n_comp = 2.0, 6
    ratio = 2.0 ** (20.0 / n_size)
    edges = [0.0] + [1e-14 * powi(ratio, k) for k in range(n_size)]
    piv = [0.5 * (a + b) for a, b in zip(edges[:-1], edges[1:])]
    pe = [0.15 + 0.6 * k / n_por for k in range(n_por + 1)]
    pm = [0.5 * (a + b) for a, b in zip(pe[:-1], pe[1:])]
    sg = 0.5
    feed_solid = 15.0 / 3600.0 / 1500.0
    ln = lambda solid: lump_lognormal(edges, piv, pe, solid, 60e-6, 1.5, 0.6, 0.0 * 1500.0 / 1000.0, sg)
    feed, one = ln(feed_solid), ln(feed_solid * tau)
    outs = [5.0 * k for k in range(1, 13)]
    outs = [t for t in outs if t < t_end] + [t_end] if t_end != 60.0 else outs
    return {
        "format": "granflow-pbm-problem/1", "case": "twin_screw_bench", "k_tau": k_tau,
        "n_comp": n_comp, "n_size": n_size, "n_porosity": n_por,
        "edges_m3": edges, "pivots_m3": piv, "virtual_pivot_m3": piv[-1] * piv[-1] / piv[-2],
        "porosity_edges": pe, "porosity_mid": pm, "pore_saturation": sg,
        "residence_time_s": [tau] * n_comp, "transport": "series",
        "feed": feed.ravel().tolist(), "y0": np.tile(one.ravel(), n_comp).tolist() + [0.0] * N_ACC,
        "aggregation": {"kernel": "sum", "beta0": 2e-7, "reference_volume_m3": 1e-12,
                        "factor": [0.1, 0.3, 1.0, 0.1, 1.0, 0.1]},
        "consolidation": [{"rate_per_s": k_tau / tau * 1.0, "min_porosity": 0.2}] * n_comp,
        "spray": {"compartment": 0, "start_s": 0.0, "end_s": 60.0, "rate_m3_s": 0.1 * 15.0 / 3600.0 / 1000.0},
        "output_times_s": outs, "rtol": 1e-6, "atol_relative": 1e-10,
    }


# ------------------------------------------------------------------------------------------------ model
def sat_min(x):
    a = 1.0 - SATURATION_BAND
    u = x - a
    m = np.where(x <= a, x, np.where(x >= 1.0 + SATURATION_BAND, 1.0, x - u * u / (4.0 * SATURATION_BAND)))
    dm = np.where(x <= a, 1.0, np.where(x >= 1.0 + SATURATION_BAND, 0.0, 1.0 - u / (2.0 * SATURATION_BAND)))
    return m, dm


def sat_weight(x):
    t = (x - (1.0 - SATURATION_BAND)) / (2.0 * SATURATION_BAND)
    inside = (t > 0) & (t < 1)
    w = np.where(t <= 0, 0.0, np.where(t >= 1, 1.0, t * t * (3 - 2 * t)))
    return w, np.where(inside, 6 * t * (1 - t) / (2.0 * SATURATION_BAND), 0.0)


class Model:
    def __init__(self, pr, tuned_lu=False):
        self.tuned_lu = tuned_lu
        self.C, self.ns, self.np_ = C, ns, npor = int(pr["n_comp"]), int(pr["n_size"]), int(pr["n_porosity"])
        self.K = K = ns * npor
        self.nb, self.nm, self.n = 3 * K, C * 3 * K, C * 3 * K + N_ACC
        arr = lambda key: np.asarray(pr[key], float)
        self.edges, self.x, self.pe, self.pm = arr("edges_m3"), arr("pivots_m3"), arr("porosity_edges"), arr(
            "porosity_mid")
        self.xv, self.sg, self.tau = float(pr["virtual_pivot_m3"]), float(pr["pore_saturation"]), arr(
            "residence_time_s")
        self.series = pr.get("transport", "series") in ("series", "Series")
        self.feed = np.asarray(pr["feed"], float).reshape(K, 3)
        self.xc = np.repeat(self.x, npor)
        self.pc = np.tile(np.arange(npor), ns)
        self.sc = np.repeat(np.arange(ns), npor)
        self.capr = POROSITY_CAP / (1.0 - POROSITY_CAP)
        agg = pr.get("aggregation")
        self.agg = agg is not None
        if self.agg:
            b0, vr = float(agg["beta0"]), float(agg.get("reference_volume_m3", 1.0))
            u, v = np.meshgrid(self.x, self.x, indexing="ij")
            base = {"constant": lambda: np.full((ns, ns), b0), "sum": lambda: b0 * (u + v) / vr,
                    "product": lambda: b0 * u * v / (vr * vr)}[agg["kernel"]]()
            self.factor = np.asarray(agg["factor"], float)
            self.bcell = base[np.ix_(self.sc, self.sc)]
            k1, k2 = np.triu_indices(K)
            hb = base[self.sc[k1], self.sc[k2]] * np.where(k1 == k2, 0.5, 1.0)
            ssum = self.x[self.sc[k1]] + self.x[self.sc[k2]]
            tsz = np.clip(np.searchsorted(self.edges, ssum, side="right") - 1, 0, ns - 1)
            lost = ~(ssum < self.edges[ns])
            keep = hb != 0.0
            # porosity lever: fixed map of the pair from the pivot pore volumes at the bins' mid porosity
            pp = self.xc * self.pm[self.pc] / (1.0 - self.pm[self.pc])
            pores = pp[k1] + pp[k2]
            eps = np.where(ssum + pores > 0, pores / (ssum + pores), 0.0)
            if npor == 1:
                plo, phi, wl = np.zeros(len(k1), int), np.zeros(len(k1), int), np.ones(len(k1))
            else:
                lo = np.clip(np.searchsorted(self.pm, eps, side="right") - 1, 0, npor - 2)
                wl = (self.pm[lo + 1] - eps) / (self.pm[lo + 1] - self.pm[lo])
                below, above = eps <= self.pm[0], eps >= self.pm[-1]
                plo = np.where(below, 0, np.where(above, npor - 1, lo))
                phi = np.where(below, 0, np.where(above, npor - 1, lo + 1))
                wl = np.where(below | above, 1.0, wl)
            off = (np.arange(C) * K)[:, None]
            ml, m = keep & lost, keep & ~lost
            self.lg1, self.lg2 = (off + k1[ml]).ravel(), (off + k2[ml]).ravel()
            self.lhbc = (self.factor[:, None] * hb[ml][None, :]).ravel()
            self.lssc = np.tile(ssum[ml], C)
            self.k1, self.k2 = k1[m], k2[m]
            self.g1, self.g2 = (off + k1[m]).ravel(), (off + k2[m]).ravel()
            self.hbc = (self.factor[:, None] * hb[m][None, :]).ravel()
            self.ssc = np.tile(ssum[m], C)
            tb = (off + tsz[m] * npor).ravel()
            self.ilo, self.ihi = tb + np.tile(plo[m], C), tb + np.tile(phi[m], C)
            self.wl = np.tile(wl[m], C)
            self.wh = 1.0 - self.wl
        i = self.sc
        self.up_x = np.where(i + 1 < ns, self.x[np.minimum(i + 1, ns - 1)], self.xv)
        self.up_cell = np.where(i + 1 < ns, np.arange(K) + npor, -1)
        self.dn_x = np.where(i > 0, self.x[np.maximum(i - 1, 0)], self.x[0])
        self.dn_cell = np.where(i > 0, np.arange(K) - npor, -1)
        cons = pr.get("consolidation") or [None] * C
        self.cons_on = np.array([e is not None and float(e["rate_per_s"]) > 0 for e in cons])
        self.crate = np.array([float(e["rate_per_s"]) if on else 0.0 for e, on in zip(cons, self.cons_on)])
        self.cem = np.array([float(e["min_porosity"]) if on else 0.5 for e, on in zip(cons, self.cons_on)])
        p = self.pc
        de = self.pe[np.minimum(p + 1, npor)] - self.pe[p]
        self.kappa = np.where((p > 0)[None, :], self.crate[:, None] *
                              np.maximum(self.pe[p][None, :] - self.cem[:, None], 0.0) / de[None, :], 0.0)
        s = pr.get("spray")
        self.spray = None if s is None or not float(s["rate_m3_s"]) > 0 else (
            int(s["compartment"]), float(s["start_s"]), float(s["end_s"]), float(s["rate_m3_s"]))
        # accumulators and balances
        self.y0 = np.concatenate([arr("y0")[: self.nm], np.zeros(N_ACC)])
        self.outs = [float(t) for t in pr["output_times_s"]]
        self.scales = self._scales(self.outs[-1])
        self.rtol = float(pr["rtol"])
        af = float(pr["atol_relative"]) * self.scales[0]      # invariants.rs Tolerance::new
        main = np.where(np.arange(self.nm) % 3 == 0, af, af * np.tile(np.repeat(self.xc, 3), C))
        self.atol = np.concatenate([main, np.full(N_ACC, np.inf)])
        self.perm = np.arange(self.n)
        if tuned_lu:
            self.perm = np.array([(c * K + k) * 3 + q for c in range(C) for q in range(3) for k in range(K)]
                                 + list(range(self.nm, self.n)))
        self.iperm = np.argsort(self.perm)
        self._build_pattern()

    # ------------------------------------------------------------------------------------------------ helpers
    def spray_active(self, t):
        s = self.spray
        return s is not None and s[1] < t <= s[2]

    def breakpoints(self):
        return [] if self.spray is None else [t for t in self.spray[1:3] if t > 0.0]

    def content(self, y):
        Y = y[: self.nm].reshape(self.C, self.K, 3)
        return np.array([Y[:, :, 0].sum(), (Y[:, :, 0] * self.xc).sum(), Y[:, :, 1].sum(), Y[:, :, 2].sum()])

    def _scales(self, t_end):
        """invariants.rs scales: max(initial content, amount fed or sprayed until t_end) per quantity."""
        f = self.feed
        fed = np.array([f[:, 0].sum(), (f[:, 0] * self.xc).sum(), f[:, 1].sum(), f[:, 2].sum()]) * t_end * self.series
        if self.spray is not None:
            fed[2] += self.spray[3] * max(min(self.spray[2], t_end) - self.spray[1], 0.0)
        sc = np.maximum(self.content(self.y0), fed)
        sc[0] = sc[0] if sc[0] > 0 else 1.0
        sc[1:] = np.where(sc[1:] > 0, sc[1:], sc[1] if sc[1] > 0 else 1.0)
        return sc

    def balance(self, y):
        """granflow's invariants.rs balance errors (number, solid, liquid, gas)."""
        a = y[self.nm:].reshape(4, 4)
        a0 = self.y0[self.nm:].reshape(4, 4)
        inv = lambda c, a: c + a[OUT] + a[LOST] - a[FEED] - a[PROC]
        return (inv(self.content(y), a) - inv(self.content(self.y0), a0)) / self.scales

    def quantile(self, y, c, q):
        """granflow's output.rs: quantile q of the envelope-volume-weighted envelope diameter of compartment c.
        envelope_distribution: v_env = x + min((l_int + G+)/F, x cap/(1 - cap)) for F > 0; quantile: drop items of
        weight <= 1e-9 x total, sort, recompute the total, centre each weight on its value, interpolate in log."""
        Y = y[: self.nm].reshape(self.C, self.K, 3)[c]
        f, lq, gs = Y[:, 0], Y[:, 1], Y[:, 2]
        ok = f > 0
        li = np.maximum(np.minimum(self.sg * gs, lq), 0.0)
        with np.errstate(all="ignore"):
            venv = self.xc + np.minimum((li + np.maximum(gs, 0.0)) / f, self.xc * self.capr)
        d, w = np.cbrt(6.0 * venv[ok] / math.pi), (f * venv)[ok]
        total = 0.0
        for v in np.maximum(w, 0.0):
            total += v
        if not total > 0 or len(w) == 0:
            return float("nan")
        keep = w > 1e-9 * total
        d, w = d[keep], w[keep]
        order = np.argsort(d, kind="stable")
        d, w = d[order], w[order]
        total = 0.0
        for v in w:
            total += v
        target, acc, prev = q * total, 0.0, None
        for v, wt in zip(d, np.maximum(w, 0.0)):
            centre = acc + 0.5 * wt
            if centre >= target:
                if prev is None or not centre > prev[1]:
                    return float(v)
                s = (target - prev[1]) / (centre - prev[1])
                return math.exp(math.log(prev[0]) + s * (math.log(v) - math.log(prev[0])))
            prev = (v, centre)
            acc += wt
        return float(d[-1]) if len(d) else float("nan")

    def d50(self, y, c):
        return self.quantile(y, c, 0.5)

    # ------------------------------------------------------------------------------------------------ RHS
    def _split(self, B, V):
        """Cell-average lever (split.rs) for every target cell (C, K) with its derivatives."""
        xi = self.xc[None, :]
        pos = B > 0
        up = pos & (V >= xi * B)
        dn = pos & ~up & (self.sc[None, :] > 0)
        none = ~(up | dn)
        xn = np.where(up, self.up_x[None, :], np.where(dn, self.dn_x[None, :], xi))
        den = np.where(none, 1.0, xi - xn)
        ni = (V - xn * B) / den
        dnb, dnv = -xn / den, 1.0 / den
        neg, big = ni < 0, ni > B
        ni = np.where(neg, 0.0, np.where(big, B, ni))
        dnb = np.where(neg, 0.0, np.where(big, 1.0, dnb))
        dnv = np.where(neg | big, 0.0, dnv)
        ni, dnb, dnv = np.where(none, B, ni), np.where(none, 1.0, dnb), np.where(none, 0.0, dnv)
        vok = V > 1e-250
        Vs = np.where(vok, V, 1.0)
        phi = np.where(vok, np.clip(xi * ni / Vs, 0.0, 1.0), 1.0)
        dpb = np.where(vok, xi * dnb / Vs, 0.0)
        dpv = np.where(vok, (xi * dnv - phi) / Vs, 0.0)
        return up, dn, none, ni, dnb, dnv, phi, dpb, dpv

    def _aggregation(self, Y, dY, acc, want_jac, jd):
        C, K = self.C, self.K
        F = np.maximum(Y[:, :, 0], 0.0)            # effective content (problem.rs effective_content)
        cap = F * self.capr * self.xc[None, :]
        L = np.minimum(np.maximum(Y[:, :, 1], 0.0), cap)
        G = np.minimum(np.maximum(Y[:, :, 2], 0.0), cap)
        bF = self.factor[:, None] * (F @ self.bcell)
        dY -= np.stack([F, L, G], axis=-1) * bF[:, :, None]
        acc[4 * PROC + 0] -= 0.5 * (F * bF).sum()
        Fc, Lc, Gc = F.ravel(), L.ravel(), G.ravel()
        hF1, hF2 = self.hbc * Fc.take(self.g1), self.hbc * Fc.take(self.g2)
        L1, L2, G1, G2 = Lc.take(self.g1), Lc.take(self.g2), Gc.take(self.g1), Gc.take(self.g2)
        e = hF2 * Fc.take(self.g1)
        n = C * K
        coll = lambda v: (np.bincount(self.ilo, v * self.wl, n) + np.bincount(self.ihi, v * self.wh, n)).reshape(C, K)
        B, V = coll(e), coll(e * self.ssc)
        Lb, Gb = coll(L1 * hF2 + hF1 * L2), coll(G1 * hF2 + hF1 * G2)
        up, dn, none, ni, dnb, dnv, phi, dpb, dpv = self._split(B, V)
        pos = B > 0
        out_i = np.stack([ni, Lb * phi, Gb * phi], axis=-1) * pos[:, :, None]
        out_n = np.stack([B - ni, Lb * (1 - phi), Gb * (1 - phi)], axis=-1) * pos[:, :, None]
        dY += out_i
        base = (np.arange(C) * K)[:, None]
        dYf = dY.reshape(n, 3)
        for side, cell in ((up & (self.up_cell >= 0)[None, :], self.up_cell), (dn, self.dn_cell)):
            dst = (base + cell[None, :])[side]
            for q in range(3):
                dYf[:, q] += np.bincount(dst, out_n[:, :, q][side], n)
        # lost: pairs beyond the top edge, the split share beyond the last pivot, the bottom cell's solid difference
        h = self.lhbc
        F1, F2 = Fc.take(self.lg1), Fc.take(self.lg2)
        el = h * F1 * F2
        acc[4 * LOST:4 * LOST + 4] += [el.sum(), (el * self.lssc).sum(),
                                       (h * (Lc.take(self.lg1) * F2 + F1 * Lc.take(self.lg2))).sum(),
                                       (h * (Gc.take(self.lg1) * F2 + F1 * Gc.take(self.lg2))).sum()]
        ml = pos & ((up & (self.up_cell < 0)[None, :]) | none)
        acc[4 * LOST:4 * LOST + 4] += [out_n[:, :, 0][ml].sum(), (V - self.xc[None, :] * ni)[ml].sum(),
                                       out_n[:, :, 1][ml].sum(), out_n[:, :, 2][ml].sum()]
        if not want_jac:
            return
        nk = n * K
        c1, c2 = np.tile(self.k1, C), np.tile(self.k2, C)
        jl1, jl2, jh1, jh2 = self.ilo * K + c1, self.ilo * K + c2, self.ihi * K + c1, self.ihi * K + c2

        def mat(d1, d2):       # d1: derivative of the pair quantity by column k1, d2: by column k2
            r = np.bincount(jl1, d1 * self.wl, nk)
            r += np.bincount(jl2, d2 * self.wl, nk)
            r += np.bincount(jh1, d1 * self.wh, nk)
            r += np.bincount(jh2, d2 * self.wh, nk)
            return r.reshape(C, K, K)

        A = (mat(hF2, hF1), mat(hF2 * self.ssc, hF1 * self.ssc), mat(self.hbc * L2, self.hbc * L1),
             mat(self.hbc * G2, self.hbc * G1))
        jd["agg"] = (F, L, G, bF, A, (up, dn, dnb, dnv, phi, dpb, dpv, Lb, Gb))

    def _consolidation(self, Y, dY, acc, want_jac, jd):
        on = self.cons_on
        if not on.any():
            return
        f, l, g = Y[:, :, 0], Y[:, :, 1], Y[:, :, 2]
        s = self.xc[None, :]
        sg = self.sg
        c, em = self.crate[:, None], self.cem[:, None]
        emr = em / (1.0 - em)
        act = (f > 1e-250) & on[:, None]
        fin = (sg > 0) & (g > 0)
        x = np.where(fin, l / (sg * np.where(fin, g, 1.0)), np.inf)
        fin = np.isfinite(x)
        m, dm = sat_min(x)
        lint = np.where(fin, sg * g * m, np.minimum(sg * g, l))
        pcap = s * self.capr
        raw = (lint + g) / np.where(act, f, 1.0)
        mc, dmc = sat_min(raw / pcap)   # C1-smoothed cap pbar = pcap m(raw/pcap) (sources.rs)
        pbar = pcap * mc
        pp = np.maximum(pbar, 0.0)
        ex = pbar - emr * s
        w, dw = sat_weight(x)
        sigma = 1.0 + sg * w
        k = c * (1.0 - em) / (s * sigma)
        r = np.where(act, k * f * (s + pp) * ex, 0.0)
        dY[:, :, 2] -= r
        acc[4 * PROC + 3] -= r.sum()
        flux = self.kappa[:, :, None] * Y
        dY -= flux
        dY[:, :-1] += flux[:, 1:] * (self.pc[1:] > 0)[None, :, None]
        if want_jac:
            # dr/dpbar = k F A with A = (s + pbar+) + [pbar > 0] ex; dpbar/dP = m'/F, dpbar/dF = -m' raw/F
            A = (s + pp) + np.where(pbar > 0, ex, 0.0)
            drf = k * ((s + pp) * ex - A * dmc * raw)
            drp = k * A * dmc
            sat = sg * g <= l
            dpl = np.where(fin, dm, np.where(sat, 0.0, 1.0))
            dpg = np.where(fin, 1.0 + sg * (m - x * dm), np.where(sat, 1.0 + sg, 1.0))
            gs = np.where(fin, g, 1.0)
            drx = np.where(dw > 0, -r / sigma * sg * dw, 0.0)
            dxl = np.where(dw > 0, drx / (sg * gs), 0.0)
            dxg = np.where(dw > 0, -drx * x / gs, 0.0)
            z = lambda v: np.where(act, v, 0.0)
            jd["cons"] = (z(drf), z(drp * dpl + dxl), z(drp * dpg + dxg))

    def rhs_parts(self, t, y, spray_on=None, want_jac=False):
        with np.errstate(all="ignore"):   # masked branches (empty cells, inf saturation ratio) may overflow
            C, K = self.C, self.K
            Y = y[: self.nm].reshape(C, K, 3)
            dY = np.zeros((C, K, 3))
            acc = np.zeros(N_ACC)
            jd = {}
            if self.agg:
                self._aggregation(Y, dY, acc, want_jac, jd)
            self._consolidation(Y, dY, acc, want_jac, jd)
            if spray_on is None:
                spray_on = self.spray_active(t)
            if spray_on and self.spray is not None:
                c, _, _, q = self.spray
                fp = np.maximum(Y[c, :, 0], 0.0)
                tot = float(fp @ self.xc)
                if tot > 0:
                    dY[c, :, 1] += q * fp * self.xc / tot
                    acc[4 * PROC + 2] += q
                    jd["spray"] = (c, q, fp, tot)
            if self.series:
                tot = lambda v: [v[:, 0].sum(), (v[:, 0] * self.xc).sum(), v[:, 1].sum(), v[:, 2].sum()]
                dY[0] += self.feed
                acc[4 * FEED:4 * FEED + 4] += tot(self.feed)
                out = Y / self.tau[:, None, None]
                dY -= out
                dY[1:] += out[:-1]
                acc[4 * OUT:4 * OUT + 4] += tot(out[-1])
            return np.concatenate([dY.ravel(), acc]), jd

    def rhs(self, t, y, spray_on=None):
        return self.rhs_parts(t, y, spray_on)[0]

    # ------------------------------------------------------------------------------------------------ Jacobian
    ROWS = (4 * OUT, 4 * OUT + 1, 4 * OUT + 2, 4 * OUT + 3, 4 * LOST, 4 * LOST + 1, 4 * LOST + 2, 4 * LOST + 3,
            4 * PROC, 4 * PROC + 3)

    def _build_pattern(self):
        """Per compartment 6 K x K blocks (FF, LF, LL, GF, GG, GL), the transport coupling, 10 dense accumulator
        rows (OUT, LOST, PROCESS number and gas)."""
        C, K = self.C, self.K
        blocks = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 2), (2, 1)]
        eye = np.eye(K, dtype=bool)
        drift = np.zeros((K, K), bool)
        if self.cons_on.any():
            a = np.nonzero(self.pc > 0)[0]
            drift[a - 1, a] = True
        rows, cols, flat = [], [], []
        for c in range(C):
            for bi, (qr, qc) in enumerate(blocks):
                if self.agg and bi < 5:
                    mask = np.ones((K, K), bool)
                elif bi in (0, 2, 4):
                    mask = eye | drift
                else:
                    mask = eye.copy()
                if bi == 1 and self.spray is not None and self.spray[0] == c:
                    mask = np.ones((K, K), bool)
                a, b = np.nonzero(mask)
                rows.append((c * K + a) * 3 + qr)
                cols.append((c * K + b) * 3 + qc)
                flat.append(((c * 6 + bi) * K + a) * K + b)
        off = C * 6 * K * K
        if self.series and C > 1:
            j = np.arange(self.nb)
            for c in range(1, C):
                rows.append(c * self.nb + j)
                cols.append((c - 1) * self.nb + j)
                flat.append(off + (c - 1) * self.nb + j)
        off += max(C - 1, 0) * self.nb
        j = np.arange(self.nm)
        for i, r in enumerate(self.ROWS):
            rows.append(np.full(self.nm, self.nm + r))
            cols.append(j)
            flat.append(off + i * self.nm + j)
        rows, cols, flat = np.concatenate(rows), np.concatenate(cols), np.concatenate(flat)
        rows, cols = self.iperm[rows], self.iperm[cols]
        order = np.lexsort((rows, cols))
        self.csc_indices = rows[order].astype(np.int32)
        self.csc_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=self.n))]).astype(np.int32)
        self.gather = flat[order]
        self.nnz = len(order)

    def jac_parts(self, t, y, spray_on=None):
        """Dense blocks (C, 6, K, K), coupling vector and accumulator rows (10, nm)."""
        C, K = self.C, self.K
        _, jd = self.rhs_parts(t, y, spray_on, want_jac=True)
        J = np.zeros((C, 6, K, K))
        FF, LF, LL, GF, GG, GL = (J[:, i] for i in range(6))
        ar = np.arange(K)
        R = np.zeros((len(self.ROWS), C, K, 3))
        if "agg" in jd:
            F, L, G, bF, (A1, A2, A3, A4), (up, dn, dnb, dnv, phi, dpb, dpv, Lb, Gb) = jd["agg"]
            fb = self.factor[:, None, None] * self.bcell[None]
            FF -= F[:, :, None] * fb
            LF -= L[:, :, None] * fb
            GF -= G[:, :, None] * fb
            for M in (FF, LL, GG):
                M[:, ar, ar] -= bF
            col = lambda v: v[:, :, None]
            dLL_i = col(phi) * A1
            dN_i = col(dnb) * A1 + col(dnv) * A2
            dLF_i = col(Lb * dpb) * A1 + col(Lb * dpv) * A2 + col(phi) * A3
            dGF_i = col(Gb * dpb) * A1 + col(Gb * dpv) * A2 + col(phi) * A4
            FF += dN_i
            LF += dLF_i
            GF += dGF_i
            LL += dLL_i
            GG += dLL_i
            nbr = (A1 - dN_i, A3 - dLF_i, A4 - dGF_i, A1 - dLL_i)
            for c in range(C):
                for side, cellmap in ((up[c] & (self.up_cell >= 0), self.up_cell), (dn[c], self.dn_cell)):
                    src = np.nonzero(side)[0]
                    dst = cellmap[src]
                    FF[c, dst] += nbr[0][c, src]
                    LF[c, dst] += nbr[1][c, src]
                    GF[c, dst] += nbr[2][c, src]
                    LL[c, dst] += nbr[3][c, src]
                    GG[c, dst] += nbr[3][c, src]
            R[8, :, :, 0] = -bF                                   # PROCESS number = -events
        if "cons" in jd:
            drf, dl_, dg_ = jd["cons"]
            GF[:, ar, ar] -= drf
            GL[:, ar, ar] -= dl_
            GG[:, ar, ar] -= dg_
            R[9, :, :, 0], R[9, :, :, 1], R[9, :, :, 2] = -drf, -dl_, -dg_   # PROCESS gas
            a = np.nonzero(self.pc > 0)[0]
            kap = self.kappa
            for M in (FF, LL, GG):
                M[:, ar, ar] -= kap
                M[:, a - 1, a] += kap[:, a]
        if "spray" in jd:
            c, q, fp, tot = jd["spray"]
            x = self.xc
            LF[c] -= q * np.outer(fp * x, x) / (tot * tot)
            LF[c, ar, ar] += q * x / tot
        # LOST rows from the invariants: d(lost_q) = -(column sums of the q rows) + d(process_q), transport excluded
        R[4, :, :, 0] = -FF.sum(1)
        R[5, :, :, 0] = -(self.xc[None, :, None] * FF).sum(1)
        R[6, :, :, 0], R[6, :, :, 1] = -LF.sum(1), -LL.sum(1)
        R[7, :, :, 0], R[7, :, :, 1], R[7, :, :, 2] = -GF.sum(1), -GL.sum(1), -GG.sum(1)
        R[4] += R[8]
        R[7] += R[9]
        coup = np.zeros(max(C - 1, 0) * self.nb)
        if self.series:
            r = 1.0 / self.tau
            for M in (FF, LL, GG):
                M[:, ar, ar] -= r[:, None]
            if C > 1:
                coup = np.repeat(r[:-1], self.nb)
            R[0, -1, :, 0], R[1, -1, :, 0] = r[-1], r[-1] * self.xc
            R[2, -1, :, 1], R[3, -1, :, 2] = r[-1], r[-1]
        return J, coup, R.reshape(len(self.ROWS), self.nm)

    def jac(self, t, y, spray_on=None):
        J, coup, R = self.jac_parts(t, y, spray_on)
        data = np.concatenate([J.ravel(), coup, R.ravel()])[self.gather]
        return sp.csc_matrix((data, self.csc_indices, self.csc_indptr), shape=(self.n, self.n))


# ------------------------------------------------------------------------------------------------ integration
class GranflowBDF(BDF):
    """scipy's BDF counting accepted steps, with an optional wall-clock deadline and progress lines. Unless
    plain_lu: its linear solve is an exact block-triangular one keeping the accumulator rows out of SuperLU (their
    columns of I - cJ are unit columns): splu of the compartment block (scipy's COLAMD, or NATURAL with
    --tuned-lu), then x_acc = b_acc - A[acc, main] x_main. Dense accumulator rows in one splu changed its pivoting
    and ordering (40x12, one sample state: LU 1.1 s against 0.64 s)."""
    accepted, deadline, progress_s, _last, nm, permc, plain_lu, t_last = 0, None, None, 0.0, 0, "COLAMD", False, 0.0

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        if GranflowBDF.plain_lu:
            return
        nm, permc = GranflowBDF.nm, GranflowBDF.permc

        def lu(A):
            self.nlu += 1
            A = A.tocsc()
            return splu(A[:nm, :nm].tocsc(), permc_spec=permc), A[nm:, :nm].tocsr()

        def solve_lu(LU, b):
            xm = LU[0].solve(b[:nm])
            return np.concatenate([xm, b[nm:] - LU[1] @ xm])

        self.lu, self.solve_lu = lu, solve_lu

    def _step_impl(self):
        now = time.perf_counter()
        if GranflowBDF.deadline is not None and now > GranflowBDF.deadline:
            return False, "wall-clock limit reached"
        ok, msg = super()._step_impl()
        GranflowBDF.accepted += int(ok)
        GranflowBDF.t_last = self.t
        if GranflowBDF.progress_s and now - GranflowBDF._last > GranflowBDF.progress_s:
            GranflowBDF._last = now
            print(f"  t={self.t:.6g} h={self.h_abs:.3g} steps={GranflowBDF.accepted} nfev={self.nfev} "
                  f"njev={self.njev} nlu={self.nlu}", file=sys.stderr, flush=True)
        return ok, msg


def integrate(m, max_wall_s=None, progress_s=None, plain_lu=False, t0=0.0):
    outs = m.outs
    tend = outs[-1]
    cuts = sorted({t for t in m.breakpoints() if t0 < t < tend})
    bounds = [t0] + cuts + [tend]
    states = {}
    nfev = njev = nlu = 0
    B = GranflowBDF
    B.accepted, B.progress_s, B.nm, B.plain_lu, B.t_last = 0, progress_s, m.nm, plain_lu, t0
    B.permc = "NATURAL" if m.tuned_lu else "COLAMD"
    B.deadline = None if max_wall_s is None else time.perf_counter() + max_wall_s
    success, message, t_reached = True, "", t0
    perm, iperm = m.perm, m.iperm
    y, atol = m.y0[perm], m.atol[perm]
    wall = 0.0
    for a, b in zip(bounds[:-1], bounds[1:]):
        on = m.spray is not None and m.spray_active(0.5 * (a + b))
        te = [t for t in outs if a < t <= b]
        fun = lambda t, z, on=on: m.rhs(t, z[iperm], on)[perm]
        jac = lambda t, z, on=on: m.jac(t, z[iperm], on)     # pattern already permuted
        clock = time.perf_counter()
        sol = solve_ivp(fun, (a, b), y, method=GranflowBDF, t_eval=te if te else [b], rtol=m.rtol, atol=atol, jac=jac)
        wall += time.perf_counter() - clock
        nfev, njev, nlu = nfev + sol.nfev, njev + sol.njev, nlu + sol.nlu
        message = sol.message
        for i, t in enumerate(sol.t):
            states[float(t)] = sol.y[iperm, i]
        if not sol.success:
            success = False
            t_reached = float(B.t_last)
            break
        t_reached = b
        y = sol.y[:, -1]
    return {"wall_s": wall, "steps": int(GranflowBDF.accepted), "nfev": int(nfev), "njev": int(njev),
            "nlu": int(nlu), "success": bool(success), "message": str(message), "t_reached_s": t_reached,
            "states": states}


def summarise(m, res, meta, keep_states=False):
    states = res.pop("states")
    times = sorted(states)
    out = {"format": "granflow-pbm-scipy-result/2", **meta, **res,
           "wall_time_s": res["wall_s"], "scipy_version": scipy.__version__, "numpy_version": np.__version__,
           "unknowns": m.n, "jacobian_nnz": m.nnz, "times_s": times,
           "outlet_d50_m_by_time": [m.d50(states[t], m.C - 1) for t in times],
           "balance_by_time": [dict(zip(("number", "solid", "liquid", "gas"), m.balance(states[t]).tolist()))
                               for t in times]}
    tend = m.outs[-1]
    fin = states.get(tend)
    out["outlet_d50_m"] = m.d50(fin, m.C - 1) if fin is not None else None
    out["outlet_d10_m"] = m.quantile(fin, m.C - 1, 0.1) if fin is not None else None
    out["outlet_d90_m"] = m.quantile(fin, m.C - 1, 0.9) if fin is not None else None
    out["d50_m_final_by_compartment"] = [m.d50(fin, c) for c in range(m.C)] if fin is not None else None
    out["balance"] = out["balance_by_time"][-1] if times else None
    if keep_states:
        out["states"] = [states[t].tolist() for t in times]
    return out


def main(argv):
    env = os.environ.get
    ap = argparse.ArgumentParser(description="SciPy BDF baseline of granflow's PBM solver benchmark (exit 0 ok, "
                                 "1 integration failed or stopped, 2 usage)")
    ap.add_argument("result", help="RESULT.json to write")
    ap.add_argument("--case", choices=["twin_screw_bench"], required=True)
    ap.add_argument("--cells", default="40x12", help="SIZESxPOROSITIES")
    ap.add_argument("--k-tau", type=float, default=0.2)
    ap.add_argument("--t-end", type=float, default=60.0)
    ap.add_argument("--max-wall-s", type=float, default=env("GRANFLOW_SCIPY_MAX_WALL_S"))
    ap.add_argument("--progress-s", type=float, default=env("GRANFLOW_SCIPY_PROGRESS_S"))
    for flag in ("--tuned-lu", "--plain-lu", "--states"):
        ap.add_argument(flag, action="store_true")
    a = ap.parse_args(argv[1:])
    try:
        ns, npor = (int(v) for v in a.cells.split("x"))
    except ValueError:
        ap.error(f"--cells: expected SIZESxPOROSITIES, got {a.cells}")
    pr = twin_screw_bench(ns, npor, a.k_tau, a.t_end)
    clock = time.perf_counter()
    m = Model(pr, tuned_lu=a.tuned_lu)
    setup = time.perf_counter() - clock
    max_wall = float(a.max_wall_s) if a.max_wall_s else None
    res = integrate(m, max_wall, float(a.progress_s) if a.progress_s else None, plain_lu=a.plain_lu)
    meta = {"case": pr["case"], "cells": f"{m.ns}x{m.np_}", "n_comp": m.C,
            "k_tau": pr.get("k_tau"), "rtol": m.rtol, "atol_relative": pr.get("atol_relative"),
            "t_end_s": m.outs[-1], "tuned_lu": m.tuned_lu, "plain_lu": a.plain_lu, "setup_time_s": setup,
            "max_wall_s": max_wall}
    out = summarise(m, res, meta, keep_states=a.states)
    with open(a.result, "w") as fh:
        json.dump(out, fh, indent=1)
    b = out["balance"] or {}
    print(f"scipy BDF {out['cells']} k_tau={out['k_tau']}: success={out['success']} wall={out['wall_s']:.2f}s "
          f"steps={out['steps']} nfev={out['nfev']} njev={out['njev']} nlu={out['nlu']} "
          f"t={out['t_reached_s']:g} outlet d50={out['outlet_d50_m']} balance "
          + " ".join(f"{k}={v:.1e}" for k, v in b.items()))
    return 0 if out["success"] else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
