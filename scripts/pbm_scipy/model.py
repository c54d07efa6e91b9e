#!/usr/bin/env python3
"""Independent SciPy implementation of granflow's discretised 2-D PBM (size x porosity, lumped liquid and gas).

Written from the specification (model.md §2.2, §3.3, §3.4, §7.4; Kumar et al. 2006 cell average technique) and
the discretisation described in the module doc comments of granflow's src/pbm/{grid,aggregation,split,sources,
kernels}.rs -- NOT translated from the Rust code (the Rust code was consulted only to pin down details of the
discretisation: end cells, empty-cell fallbacks, clamps). It is the SciPy baseline the Rust BDF solver is benchmarked against: the right-hand side and an
analytic sparse Jacobian are vectorised with numpy and integrated by scipy.integrate.solve_ivp(method="BDF").

Usage:  python model.py PROBLEM.json RESULT.json [--check-only] [--lever-jacobian] [--tuned-lu]
                                                [--max-wall-s=S] [--progress-s=S]
(--max-wall-s / GRANFLOW_SCIPY_MAX_WALL_S: stop the integration after S seconds, reported as success=false with
the states reached so far; --progress-s / GRANFLOW_SCIPY_PROGRESS_S: progress line on stderr every S seconds.)

State: compartment c, cell k = size*n_por + por, quantity q (0 number F, 1 lumped liquid L, 2 lumped gas G) at
index (c*K + k)*3 + q.  For compartment c (pivots x_i, porosity mid-points e_p, pore saturation S_g):

  dF_c/dt = R_agg(F) + R_drift + F_{c-1}/tau_{c-1} - F_c/tau_c   (+ feed for c = 0)
  dL_c/dt = R^L_agg + R^L_drift + [spray]  Q F_k x_k / sum_j max(F_j,0) x_j  + transport
  dG_c/dt = R^G_agg + R^G_drift - r_cons,k + transport

Granule bookkeeping (model.md §2.1): l_int = min(S_g g, l), porosity eps = (l_int+g)/(s+l_int+g).

Aggregation (§2.2, unordered cell pairs a <= b): e = (1 - delta_ab/2) beta_ab F_a F_b with beta_ab =
factor_c * beta(x_i, x_j) (constant b0, sum b0(u+v)/v_ref, product b0 u v/v_ref^2). Deaths: F_a, L_a, G_a lose
F_a*sum_b beta_ab F_b, L_a*sum_b beta_ab F_b, G_a*sum_b beta_ab F_b. Newborn: count e, solid e(x_i+x_j), liquid
(1-delta/2) beta (L_a F_b + F_a L_b), gas likewise; its size cell is the one holding x_i+x_j (lost if >= top
edge); its porosity eps(x_i+x_j, lbar_a+lbar_b, gbar_a+gbar_b) (lbar = L/F; empty cells: dry granule at the bin
mid porosity) is shared between the two porosity mid-points around it by a linear lever w (all to the end bin
outside them).

Cell average (§7.4, Kumar et al. 2006): births (B, V, L_b, G_b) collected in cell (i, p) go to pivot x_i and the
neighbour x_n on the side of vbar = V/B:  n_i = (V - x_n B)/(x_i - x_n) clamped to [0, B], n_n = B - n_i;
liquid and gas follow the solid share phi = x_i n_i / V.  Beyond the last pivot the neighbour is a virtual pivot
(lost share); with no neighbour (first cell) everything stays at x_i. As in granflow, births are deposited only
where B > 0.

Consolidation (§3.3): dP/dt = -c(1-eps_min)(s+P)/s [P - eps_min s/(1-eps_min)] per granule (P = pore volume);
lumped: r = k F (s + pbar)(pbar - eps' s), k = c(1-eps_min)/(s sigma), pbar = P/F, with sigma = 1 + S_g w(x),
x = l/(S_g g), w the C1 smoothstep over [1-0.1, 1+0.1] (saturated pores lose liquid with their gas). Upwind
porosity drift: every quantity of bin p>0 moves to bin p-1 at rate kappa_p = c max(0, e_{p-1/2} - eps_min)/de_p.

Liquid addition (§3.4) into one compartment on (start, end], in proportion to solid volume.
Transport: series first-order, feed (constant rates) into compartment 0.

Jacobian: exact except that -- exactly as granflow documents for its own Jacobian -- the porosity-lever weights of
aggregation births are held fixed (their sensitivity through lbar = L/F, gbar = G/F is omitted). The cell-average
split derivatives follow the same formulas as the value (phi's clamp is not differentiated, only relevant at
round-off). selftest.py checks the Jacobian against central differences of the RHS with the levers frozen.
Integration: solve_ivp(method=BDF subclass that only counts accepted steps, t_eval=output times, rtol, atol per
unknown, jac -> scipy.sparse.csc_matrix with a fixed pattern: per compartment the dense K x K blocks FF, LF, LL,
GF, GG, the diagonal GL and the transport coupling to the previous compartment). solve_ivp is restarted at the
spray window edges; the spray is on in a segment iff it is active at the segment midpoint (as granflow's
integrators evaluate the window at step midpoints). If y0/atol/checks carry granflow's 16 accumulators after the
compartment unknowns, they are ignored (only the n_comp*3K unknowns are integrated).

Option --lever-jacobian (not the default, not granflow's choice) adds the lever sensitivity through the parents'
numbers F_a (d lbar_a/dF_a = -lbar_a/F_a, likewise gbar), which stays inside the block pattern; the L_a and G_a
columns of the lever sensitivity would leave the pattern and are always omitted.
Option --tuned-lu (not the default): the state is integrated in quantity-major order and scipy's BDF factorises
with splu(permc_spec="NATURAL") instead of COLAMD, which keeps each compartment block block-triangular (about
2.4x cheaper LU on the 6 x 40 x 12 problem). The default is plain solve_ivp(method="BDF").
"""
import json
import os
import sys
import time

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.integrate import BDF, solve_ivp

SATURATION_BAND = 0.1


class Model:
    def __init__(self, pr, lever_jacobian=False, tuned_lu=False):
        self.lever_jacobian = lever_jacobian
        self.tuned_lu = tuned_lu
        if pr.get("format") != "granflow-pbm-problem/1":
            raise ValueError(f"unexpected problem format {pr.get('format')!r}")
        if pr.get("breakage") not in (None, {}, "none"):
            raise ValueError("breakage is not supported by the SciPy baseline")
        if pr.get("scheme", "cell_average") not in ("cell_average", "CellAverage", "cell-average"):
            raise ValueError("only the cell-average scheme is supported")
        self.C = C = int(pr["n_comp"])
        self.ns = ns = int(pr["n_size"])
        self.np_ = npor = int(pr["n_porosity"])
        self.K = K = ns * npor
        self.nb = 3 * K
        self.n = C * self.nb
        self.edges = np.asarray(pr["edges_m3"], float)
        self.x = np.asarray(pr["pivots_m3"], float)
        self.xv = float(pr["virtual_pivot_m3"])
        self.pe = np.asarray(pr["porosity_edges"], float)
        self.pm = np.asarray(pr["porosity_mid"], float)
        self.sg = float(pr["pore_saturation"])
        self.tau = np.asarray(pr["residence_time_s"], float)
        self.series = pr.get("transport", "series") in ("series", "Series")
        self.feed = np.asarray(pr["feed"], float).reshape(K, 3)
        assert len(self.edges) == ns + 1 and len(self.x) == ns and len(self.pm) == npor
        self.xc = np.repeat(self.x, npor)            # pivot of every cell
        self.pc = np.tile(np.arange(npor), ns)       # porosity bin of every cell
        self.sc = np.repeat(np.arange(ns), npor)     # size index of every cell

        # ---- aggregation
        agg = pr.get("aggregation")
        self.agg = agg is not None
        if self.agg:
            b0, vr = float(agg["beta0"]), float(agg.get("reference_volume_m3", 1.0))
            kern = agg["kernel"]
            u, v = np.meshgrid(self.x, self.x, indexing="ij")
            if kern == "constant":
                base = np.full((ns, ns), b0)
            elif kern == "sum":
                base = b0 * (u + v) / vr
            elif kern == "product":
                base = b0 * u * v / (vr * vr)
            else:
                raise ValueError(f"unsupported kernel {kern!r}")
            self.factor = np.asarray(agg["factor"], float)
            # full cell x cell kernel (without factor) for deaths
            self.bcell = base[np.ix_(self.sc, self.sc)]
            k1, k2 = np.triu_indices(K)
            hb = base[self.sc[k1], self.sc[k2]] * np.where(k1 == k2, 0.5, 1.0)
            ssum = self.x[self.sc[k1]] + self.x[self.sc[k2]]
            tgt = np.searchsorted(self.edges, ssum, side="right") - 1
            tgt = np.clip(tgt, 0, ns - 1)
            lost = ~(ssum < self.edges[ns])
            keep = (hb != 0.0)
            self.lost_pairs = (k1[keep & lost], k2[keep & lost], hb[keep & lost], ssum[keep & lost])
            m = keep & ~lost
            self.k1, self.k2, self.hb, self.ssum, self.tsz = k1[m], k2[m], hb[m], ssum[m], tgt[m]
            self.tbase = self.tsz * npor             # target cell = tbase + porosity bin
            off = (np.arange(C) * K)[:, None]
            self.toff = (off + self.tbase[None, :]).ravel()   # global target index c*K + cell, minus the bin
            self.g1 = (off + self.k1[None, :]).ravel()        # global cell indices of the pair partners
            self.g2 = (off + self.k2[None, :]).ravel()
            self.hbc = (self.factor[:, None] * self.hb[None, :]).ravel()
            self.ssc = np.tile(self.ssum, C)
        # ---- split constants per target cell (size i, neighbour up / down)
        i = self.sc
        self.up_x = np.where(i + 1 < ns, self.x[np.minimum(i + 1, ns - 1)], self.xv)
        self.up_cell = np.where(i + 1 < ns, np.arange(K) + npor, -1)     # -1: lost (virtual pivot)
        self.dn_x = np.where(i > 0, self.x[np.maximum(i - 1, 0)], np.nan)
        self.dn_cell = np.where(i > 0, np.arange(K) - npor, -1)
        # ---- consolidation
        cons = pr.get("consolidation") or [None] * C
        self.cons = []
        for c in range(C):
            e = cons[c]
            if e is None or float(e["rate_per_s"]) <= 0.0:
                self.cons.append(None)
                continue
            rate, em = float(e["rate_per_s"]), float(e["min_porosity"])
            p = self.pc
            kappa = np.where(
                p > 0, rate * np.maximum(self.pe[p] - em, 0.0) / (self.pe[p + 1] - self.pe[p]), 0.0)
            self.cons.append((rate, em, kappa))
        # ---- spray
        s = pr.get("spray")
        self.spray = None
        if s is not None and float(s["rate_m3_s"]) > 0.0:
            self.spray = (int(s["compartment"]), float(s["start_s"]), float(s["end_s"]), float(s["rate_m3_s"]))
        # option tuned_lu: integrate internally in quantity-major order (c, q, k), z = y[perm], so that every
        # compartment block is block lower triangular (F | L on F, L | G on F, L, G) for an unpermuted LU
        self.perm = np.arange(self.n)
        if tuned_lu:
            self.perm = np.array([(c * K + k) * 3 + q for c in range(C) for q in range(3) for k in range(K)])
        self.iperm = np.argsort(self.perm)
        self._build_pattern()

    # ------------------------------------------------------------------------------------------------ helpers
    def spray_active(self, t):
        s = self.spray
        return s is not None and t > s[1] and t <= s[2]

    def breakpoints(self):
        if self.spray is None:
            return []
        return [t for t in (self.spray[1], self.spray[2]) if t > 0.0]

    def per_particle(self, F, L, G):
        """lbar, gbar per cell; empty/invalid cells: dry granules at the bin mid porosity."""
        with np.errstate(divide="ignore", invalid="ignore"):
            l = L / F
            g = G / F
        ok = (F > 0) & np.isfinite(l) & np.isfinite(g) & (l >= 0) & (g >= 0)
        gdef = self.gas_for_porosity(self.xc, 0.0, self.pm[self.pc])
        self._pp = (np.where(ok, l, 0.0), np.where(ok, g, gdef), ok)
        return self._pp[0], self._pp[1]

    def gas_for_porosity(self, s, l, eps):
        p = s * eps / (1.0 - eps)
        sg = self.sg
        return np.where(l * (1.0 + sg) >= sg * p, p / (1.0 + sg), np.maximum(p - l, 0.0))

    def porosity(self, s, l, g):
        sg = self.sg
        p = np.maximum(np.minimum(sg * g, l), 0.0) + np.maximum(g, 0.0)
        d = s + p
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(d > 0, p / np.where(d > 0, d, 1.0), 0.0)

    def levers(self, lbar, gbar):
        """Porosity lever of every pair (rows: compartments): (p_lo, p_hi, w_lo). The newborn's porosity
        eps(x_i + x_j, lbar_a + lbar_b, gbar_a + gbar_b) is shared between the mid-points pm[p], pm[p+1] around it;
        outside [pm[0], pm[-1]] the clipped weight puts everything into the end bin (same as (end, end, 1))."""
        lb, gb = lbar.ravel(), gbar.ravel()
        l = lb.take(self.g1) + lb.take(self.g2)
        g = gb.take(self.g1) + gb.take(self.g2)       # lbar, gbar >= 0 (per_particle), x_i + x_j > 0
        p = np.minimum(self.sg * g, l) + g
        eps = p / (self.ssc + p)
        pm, npor = self.pm, self.np_
        if npor == 1:
            z = np.zeros(eps.shape, np.intp)
            return z, z, np.ones(eps.shape)
        lo = np.searchsorted(pm, eps, side="right") - 1
        np.clip(lo, 0, npor - 2, out=lo)
        w = (pm[lo + 1] - eps) / (pm[lo + 1] - pm[lo])
        np.clip(w, 0.0, 1.0, out=w)
        return lo, lo + 1, w

    # ------------------------------------------------------------------------------------------------ RHS
    def _agg_births(self, F, L, G, lev, want_jac):
        """Births collected per target cell (C, K) and, for the Jacobian, d(B,V,Lb,Gb)/d(state) as K x K
        matrices per compartment: dB/dF = A1, dV/dF = A2, dLb/dF = A3, dLb/dL = A1, dGb/dF = A4, dGb/dG = A1."""
        C, K = self.C, self.K
        hb = self.hbc
        Fc, Lc, Gc = F.ravel(), L.ravel(), G.ravel()
        g1, g2 = self.g1, self.g2
        F1, F2 = Fc.take(g1), Fc.take(g2)
        hF1, hF2 = hb * F1, hb * F2
        L1, L2, G1, G2 = Lc.take(g1), Lc.take(g2), Gc.take(g1), Gc.take(g2)
        e = hF2 * F1
        lb = L1 * hF2 + hF1 * L2
        gb = G1 * hF2 + hF1 * G2
        plo, phi, wl = lev
        ilo = self.toff + plo
        ihi = self.toff + phi
        wh = 1.0 - wl
        n = C * K

        def acc(v):
            return (np.bincount(ilo, v * wl, n) + np.bincount(ihi, v * wh, n)).reshape(C, K)

        B, V, Lb, Gb = acc(e), acc(e * self.ssc), acc(lb), acc(gb)
        if not want_jac:
            return B, V, Lb, Gb, None
        nk = n * K
        c1, c2 = np.tile(self.k1, C), np.tile(self.k2, C)
        jl1, jl2, jh1, jh2 = ilo * K + c1, ilo * K + c2, ihi * K + c1, ihi * K + c2

        def mat(d1, d2):
            # d1: derivative of the pair quantity with respect to column k1, d2: with respect to k2
            r = np.bincount(jl1, d1 * wl, nk)
            r += np.bincount(jl2, d2 * wl, nk)
            r += np.bincount(jh1, d1 * wh, nk)
            r += np.bincount(jh2, d2 * wh, nk)
            return r.reshape(C, K, K)

        A1 = mat(hF2, hF1)
        A2 = mat(hF2 * self.ssc, hF1 * self.ssc)
        A3 = mat(hb * L2, hb * L1)
        A4 = mat(hb * G2, hb * G1)
        if self.lever_jacobian and self.np_ > 1:
            # Option (not in granflow's Jacobian): sensitivity of the porosity-lever weight w to the number F_a
            # of each parent through lbar_a = L_a/F_a, gbar_a = G_a/F_a (valid cells only; the L_a and G_a
            # columns would leave the block pattern and are still omitted).
            lbar, gbar, valid = self._pp
            lbc, gbc = lbar.ravel(), gbar.ravel()
            l = lbc.take(g1) + lbc.take(g2)
            g = gbc.take(g1) + gbc.take(g2)
            sat = self.sg * g <= l                     # min(S_g g, l) = S_g g
            p = np.where(sat, self.sg * g, l) + g
            deps_dp = self.ssc / (self.ssc + p) ** 2
            pm = self.pm
            dw_deps = np.where((wl > 0) & (wl < 1), -1.0 / (pm[phi] - pm[plo]), 0.0)
            dp_dl = np.where(sat, 0.0, 1.0)
            dp_dg = np.where(sat, 1.0 + self.sg, 1.0)
            vc = valid.ravel()
            with np.errstate(all="ignore"):
                inv = np.where(vc, -1.0 / np.where(vc, Fc, 1.0), 0.0)   # d lbar/dF = -lbar/F
            k = dw_deps * deps_dp
            dw1 = k * (dp_dl * lbc.take(g1) + dp_dg * gbc.take(g1)) * inv.take(g1)
            dw2 = k * (dp_dl * lbc.take(g2) + dp_dg * gbc.take(g2)) * inv.take(g2)

            def lmat(v):
                r = np.bincount(jl1, v * dw1, nk)
                r += np.bincount(jl2, v * dw2, nk)
                r -= np.bincount(jh1, v * dw1, nk)
                r -= np.bincount(jh2, v * dw2, nk)
                return r.reshape(C, K, K)

            A1F, A2F, A3F, A4F = lmat(e), lmat(e * self.ssc), lmat(lb), lmat(gb)
            return B, V, Lb, Gb, (A1, A2, A3, A4, A1F, A2F, A3F, A4F)
        return B, V, Lb, Gb, (A1, A2, A3, A4, None, None, None, None)

    def _split(self, B, V):
        """Cell-average lever for every target cell (C, K): n_i, phi and derivatives; neighbour cell per cell."""
        xi = self.xc[None, :]
        pos = B > 0
        upside = pos & (V >= xi * B)
        dnside = pos & ~upside & (self.sc[None, :] > 0)
        none = ~(upside | dnside)
        xn = np.where(upside, self.up_x[None, :], np.where(dnside, self.dn_x[None, :], xi))
        den = np.where(none, 1.0, xi - xn)
        ni = (V - xn * B) / den
        dnb, dnv = -xn / den, 1.0 / den
        neg, big = ni < 0, ni > B
        ni = np.where(neg, 0.0, np.where(big, B, ni))
        dnb = np.where(neg, 0.0, np.where(big, 1.0, dnb))
        dnv = np.where(neg | big, 0.0, dnv)
        ni = np.where(none, B, ni)
        dnb = np.where(none, 1.0, dnb)
        dnv = np.where(none, 0.0, dnv)
        vok = V > 1e-250
        Vs = np.where(vok, V, 1.0)
        phi = np.where(vok, np.clip(xi * ni / Vs, 0.0, 1.0), 1.0)
        dpb = np.where(vok, xi * dnb / Vs, 0.0)
        dpv = np.where(vok, (xi * dnv - phi) / Vs, 0.0)
        return upside, dnside, ni, dnb, dnv, phi, dpb, dpv

    def rhs_parts(self, t, y, spray_on=None, lev=None, want_jac=False, want_lost=False):
        # masked branches (empty cells, inactive consolidation) may overflow or divide by zero: harmless
        with np.errstate(all="ignore"):
            return self._rhs_parts(t, y, spray_on, lev, want_jac, want_lost)

    def _rhs_parts(self, t, y, spray_on, lev, want_jac, want_lost):
        C, K = self.C, self.K
        Y = y.reshape(C, K, 3)
        F, L, G = Y[:, :, 0], Y[:, :, 1], Y[:, :, 2]
        dY = np.zeros((C, K, 3))
        jd = {}
        lost = np.zeros((C, 4))
        if self.agg:
            lbar, gbar = self.per_particle(F, L, G)
            if lev is None:
                lev = self.levers(lbar, gbar)
            bF = self.factor[:, None] * (F @ self.bcell.T)     # sum_b beta_ab F_b  (bcell symmetric)
            dY[:, :, 0] -= F * bF
            dY[:, :, 1] -= L * bF
            dY[:, :, 2] -= G * bF
            B, V, Lb, Gb, A = self._agg_births(F, L, G, lev, want_jac)
            up, dn, ni, dnb, dnv, phi, dpb, dpv = self._split(B, V)
            pos = B > 0
            nn = B - ni
            out_i = np.stack([ni, Lb * phi, Gb * phi], axis=-1) * pos[:, :, None]
            out_n = np.stack([nn, Lb * (1 - phi), Gb * (1 - phi)], axis=-1) * pos[:, :, None]
            dY += out_i
            upc = self.up_cell[None, :]
            for c in range(C):
                m = up[c] & (self.up_cell >= 0)
                dY[c, self.up_cell[m]] += out_n[c, m]
                m2 = dn[c]
                dY[c, self.dn_cell[m2]] += out_n[c, m2]
            if want_lost:
                lp1, lp2, lhb, lss = self.lost_pairs
                h = self.factor[:, None] * lhb[None, :]
                el = h * F[:, lp1] * F[:, lp2]
                lost[:, 0] += el.sum(1)
                lost[:, 1] += (el * lss).sum(1)
                lost[:, 2] += (h * (L[:, lp1] * F[:, lp2] + F[:, lp1] * L[:, lp2])).sum(1)
                lost[:, 3] += (h * (G[:, lp1] * F[:, lp2] + F[:, lp1] * G[:, lp2])).sum(1)
                ml = up & (upc < 0)
                lost[:, 0] += (nn * ml).sum(1)
                lost[:, 1] += ((V - self.xc[None, :] * ni) * ml * pos).sum(1)
                lost[:, 2] += (out_n[:, :, 1] * ml).sum(1)
                lost[:, 3] += (out_n[:, :, 2] * ml).sum(1)
            if want_jac:
                jd["agg"] = (bF, A, (up, dn, ni, dnb, dnv, phi, dpb, dpv, Lb, Gb))
        # consolidation
        for c in range(C):
            cn = self.cons[c]
            if cn is None:
                continue
            rate, em, kappa = cn
            f, l, g = F[c], L[c], G[c]
            s = self.xc
            sg = self.sg
            emr = em / (1.0 - em)
            act = (f > 1e-250) & (g > 0)
            fs = np.where(act, f, 1.0)
            pbar = (np.maximum(np.minimum(sg * g, l), 0.0) + g) / fs
            ex = pbar - emr * s
            act &= (ex > 0) & np.isfinite(pbar)
            if sg > 0:
                with np.errstate(divide="ignore", invalid="ignore"):
                    xx = l / (sg * np.where(g > 0, g, 1.0))
            else:
                xx = np.full(K, np.inf)
            tt = (xx - (1.0 - SATURATION_BAND)) / (2.0 * SATURATION_BAND)
            w = np.where(tt <= 0, 0.0, np.where(tt >= 1, 1.0, tt * tt * (3 - 2 * tt)))
            dw = np.where((tt > 0) & (tt < 1), 6 * tt * (1 - tt) / (2 * SATURATION_BAND), 0.0)
            sigma = 1.0 + sg * w
            k = rate * (1.0 - em) / (s * sigma)
            r = np.where(act, k * f * (s + pbar) * ex, 0.0)
            dY[c, :, 2] -= r
            # drift
            flux = kappa[:, None] * Y[c]
            dY[c] -= flux
            m = self.pc > 0
            dY[c, np.nonzero(m)[0] - 1] += flux[m]
            if want_jac:
                saturated = sg * g <= l
                drf = k * (s * ex - pbar * (s + pbar))
                drp = k * (ex + s + pbar)
                dpl = np.where(saturated, 0.0, 1.0)
                dpg = np.where(saturated, 1.0 + sg, 1.0)
                if sg > 0:
                    gg = np.where(g > 0, g, 1.0)
                    drx = np.where(dw > 0, -r / sigma * sg * dw, 0.0)
                    dl_ = drp * dpl + drx / (sg * gg)
                    dg_ = drp * dpg - drx * xx / gg
                else:
                    dl_, dg_ = drp * dpl, drp * dpg
                jd[("cons", c)] = (np.where(act, drf, 0.0), np.where(act, dl_, 0.0), np.where(act, dg_, 0.0), kappa)
        # spray
        if spray_on is None:
            spray_on = self.spray_active(t)
        if spray_on and self.spray is not None:
            c, _, _, q = self.spray
            fp = np.maximum(F[c], 0.0)
            tot = float(fp @ self.xc)
            if tot > 0:
                dY[c, :, 1] += q * fp * self.xc / tot
                if want_jac:
                    jd["spray"] = (c, q, fp, tot)
        # transport + feed
        if self.series:
            dY[0] += self.feed
            out = Y / self.tau[:, None, None]
            dY -= out
            dY[1:] += out[:-1]
        if want_lost:
            return dY.ravel(), jd, lost
        return dY.ravel(), jd

    def rhs(self, t, y, spray_on=None):
        return self.rhs_parts(t, y, spray_on)[0]

    # ------------------------------------------------------------------------------------------------ Jacobian
    def _build_pattern(self):
        """Sparsity: per compartment 6 K x K blocks (FF, LF, LL, GF, GG, GL) + transport coupling."""
        C, K = self.C, self.K
        blocks = [(0, 0), (1, 0), (1, 1), (2, 0), (2, 2), (2, 1)]
        eye = np.eye(K, dtype=bool)
        drift = np.zeros((K, K), bool)
        if any(c is not None for c in self.cons):
            a = np.nonzero(self.pc > 0)[0]
            drift[a - 1, a] = True
        rows, cols, flat = [], [], []
        KK = K * K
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
        nbig = C * 6 * KK
        if self.series and C > 1:
            j = np.arange(self.nb)
            for c in range(1, C):
                rows.append(c * self.nb + j)
                cols.append((c - 1) * self.nb + j)
                flat.append(nbig + (c - 1) * self.nb + j)
        rows, cols, flat = np.concatenate(rows), np.concatenate(cols), np.concatenate(flat)
        rows, cols = self.iperm[rows], self.iperm[cols]      # identity unless tuned_lu
        order = np.lexsort((rows, cols))   # CSC order: by column, then row
        self.csc_indices = rows[order].astype(np.int32)
        self.csc_indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=self.n))]).astype(np.int32)
        self.gather = flat[order]
        self.nnz = len(order)

    def jac_blocks(self, t, y, spray_on=None, lev=None):
        """Dense per-compartment blocks (C, 6, K, K) and coupling vector (as in _build_pattern)."""
        C, K = self.C, self.K
        Y = y.reshape(C, K, 3)
        F, L, G = Y[:, :, 0], Y[:, :, 1], Y[:, :, 2]
        _, jd = self.rhs_parts(t, y, spray_on, lev=lev, want_jac=True)
        J = np.zeros((C, 6, K, K))
        FF, LF, LL, GF, GG, GL = (J[:, i] for i in range(6))
        ar = np.arange(K)
        if self.agg:
            bF, (A1, A2, A3, A4, A1F, A2F, A3F, A4F), (up, dn, ni, dnb, dnv, phi, dpb, dpv, Lb, Gb) = jd["agg"]
            fb = self.factor[:, None, None] * self.bcell[None]
            # deaths
            FF -= F[:, :, None] * fb
            LF -= L[:, :, None] * fb
            GF -= G[:, :, None] * fb
            for M in (FF, LL, GG):
                M[:, ar, ar] -= bF
            # births, own cell part
            col = lambda v: v[:, :, None]
            dLL_i = col(phi) * A1
            dLL_n = A1 - dLL_i
            if A1F is not None:   # F columns also carry the lever sensitivity (option lever_jacobian)
                A1, A2, A3, A4 = A1 + A1F, A2 + A2F, A3 + A3F, A4 + A4F
            dN_i = col(dnb) * A1 + col(dnv) * A2
            dLF_i = col(Lb * dpb) * A1 + col(Lb * dpv) * A2 + col(phi) * A3
            dGF_i = col(Gb * dpb) * A1 + col(Gb * dpv) * A2 + col(phi) * A4
            FF += dN_i
            LF += dLF_i
            GF += dGF_i
            LL += dLL_i
            GG += dLL_i
            dN_n = A1 - dN_i
            dLF_n = A3 - dLF_i
            dGF_n = A4 - dGF_i
            for c in range(C):
                for side, cellmap in ((up[c] & (self.up_cell >= 0), self.up_cell), (dn[c], self.dn_cell)):
                    src = np.nonzero(side)[0]
                    dst = cellmap[src]
                    FF[c, dst] += dN_n[c, src]
                    LF[c, dst] += dLF_n[c, src]
                    GF[c, dst] += dGF_n[c, src]
                    LL[c, dst] += dLL_n[c, src]
                    GG[c, dst] += dLL_n[c, src]
        for c in range(C):
            key = ("cons", c)
            if key not in jd:
                continue
            drf, dl_, dg_, kappa = jd[key]
            GF[c, ar, ar] -= drf
            GL[c, ar, ar] -= dl_
            GG[c, ar, ar] -= dg_
            a = np.nonzero(self.pc > 0)[0]
            for M in (FF[c], LL[c], GG[c]):
                M[ar, ar] -= kappa
                M[a - 1, a] += kappa[a]
        if "spray" in jd:
            c, q, fp, tot = jd["spray"]
            x = self.xc
            LF[c] -= q * np.outer(fp * x, x) / (tot * tot)
            LF[c, ar, ar] += q * x / tot
        coup = np.zeros(max(C - 1, 0) * self.nb)
        if self.series:
            r = 1.0 / self.tau
            for M in (FF, LL, GG):
                M[:, ar, ar] -= r[:, None]
            if C > 1:
                coup = np.repeat(r[:-1], self.nb)
        return J, coup

    def jac(self, t, y, spray_on=None, lev=None):
        J, coup = self.jac_blocks(t, y, spray_on, lev)
        full = np.concatenate([J.ravel(), coup])
        data = full[self.gather]
        return sp.csc_matrix((data, self.csc_indices, self.csc_indptr), shape=(self.n, self.n))


class CountingBDF(BDF):
    """scipy's BDF, unchanged, counting accepted steps (solve_ivp's t is the t_eval grid otherwise); optionally
    stops at a wall-clock deadline (reported as a failure) and prints progress to stderr."""
    accepted = 0
    deadline = None
    progress_s = None
    _last = 0.0

    def _step_impl(self):
        now = time.perf_counter()
        if CountingBDF.deadline is not None and now > CountingBDF.deadline:
            return False, "wall-clock limit reached"
        ok, msg = super()._step_impl()
        if ok:
            CountingBDF.accepted += 1
        if CountingBDF.progress_s and now - CountingBDF._last > CountingBDF.progress_s:
            CountingBDF._last = now
            print(f"  t={self.t:.6g} h={self.h_abs:.3g} steps={CountingBDF.accepted} nfev={self.nfev} "
                  f"njev={self.njev} nlu={self.nlu}", file=sys.stderr, flush=True)
        return ok, msg


class TunedLUBDF(CountingBDF):
    """Option --tuned-lu: SuperLU without column reordering (permc_spec="NATURAL") on the quantity-major state."""

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        from scipy.sparse.linalg import splu

        def lu(A):
            self.nlu += 1
            return splu(A, permc_spec="NATURAL")

        self.lu = lu


def integrate(m, pr, max_wall_s=None, progress_s=None):
    y0 = np.asarray(pr["y0"], float)[: m.n]
    outs = [float(t) for t in pr["output_times_s"]]
    t0 = float(pr.get("t0_s", 0.0))
    rtol = float(pr["rtol"])
    atol = np.asarray(pr["atol"], float)[: m.n]
    tend = outs[-1]
    cuts = sorted({t for t in m.breakpoints() if t0 < t < tend})
    bounds = [t0] + cuts + [tend]
    states = {}
    if outs and outs[0] <= t0:
        states[outs[0]] = y0.copy()
    nfev = njev = nlu = 0
    CountingBDF.accepted = 0
    success, message = True, ""
    perm, iperm = m.perm, m.iperm
    y = y0[perm]
    atol = atol[perm]
    method = TunedLUBDF if m.tuned_lu else CountingBDF
    wall = 0.0
    CountingBDF.deadline = None if max_wall_s is None else time.perf_counter() + max_wall_s
    CountingBDF.progress_s = progress_s
    for a, b in zip(bounds[:-1], bounds[1:]):
        on = m.spray is not None and m.spray_active(0.5 * (a + b))
        te = [t for t in outs if a < t <= b]
        if m.tuned_lu:
            fun = lambda t, z, on=on: m.rhs(t, z[iperm], on)[perm]
            jac = lambda t, z, on=on: m.jac(t, z[iperm], on)     # pattern already permuted
        else:
            fun = lambda t, yy, on=on: m.rhs(t, yy, on)
            jac = lambda t, yy, on=on: m.jac(t, yy, on)
        clock = time.perf_counter()
        sol = solve_ivp(fun, (a, b), y, method=method, t_eval=te if te else [b], rtol=rtol, atol=atol, jac=jac)
        wall += time.perf_counter() - clock
        nfev += sol.nfev
        njev += sol.njev
        nlu += sol.nlu
        message = sol.message
        if not sol.success:
            success = False
            break
        for i, t in enumerate(sol.t):
            states[float(t)] = sol.y[iperm, i]
        y = sol.y[:, -1]
    times = [t for t in outs if t in states]
    return {
        "format": "granflow-pbm-scipy-result/1",
        "scipy_version": scipy.__version__,
        "numpy_version": np.__version__,
        "wall_time_s": wall,
        "nfev": int(nfev),
        "njev": int(njev),
        "nlu": int(nlu),
        "steps": int(CountingBDF.accepted),
        "success": bool(success),
        "message": str(message),
        "times_s": times,
        "states": [states[t].tolist() for t in times],
    }


def check(m, pr):
    """Compare the RHS with the Rust values; returns the worst relative difference."""
    worst = 0.0
    for i, ch in enumerate(pr.get("checks", [])):
        y = np.asarray(ch["y"], float)[: m.n]
        fr = np.asarray(ch["f"], float)[: m.n]
        f = m.rhs(float(ch["t"]), y)
        parts = []
        for q, name in enumerate("FLG"):
            d = np.abs(f[q::3] - fr[q::3]).max()
            s = np.abs(fr[q::3]).max()
            rel = d / s if s > 0 else d
            worst = max(worst, rel)
            parts.append(f"{name}: max|d|/max|f| = {rel:.3e} (max|f| {s:.3e})")
        print(f"check {i} t={ch['t']:g}: " + "; ".join(parts))
    return worst


def main(argv):
    args = [a for a in argv[1:] if not a.startswith("--")]
    flags = {a for a in argv[1:] if a.startswith("--")}
    if len(args) < 1 or (len(args) < 2 and "--check-only" not in flags):
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        print("usage: model.py PROBLEM.json RESULT.json [--check-only] [--lever-jacobian] [--tuned-lu] "
              "[--max-wall-s=S] [--progress-s=S]", file=sys.stderr)
        return 2
    with open(args[0]) as fh:
        pr = json.load(fh)
    clock = time.perf_counter()
    m = Model(pr, lever_jacobian="--lever-jacobian" in flags, tuned_lu="--tuned-lu" in flags)
    setup = time.perf_counter() - clock
    if pr.get("checks"):
        worst = check(m, pr)
        print(f"RHS check: worst relative difference {worst:.3e} ({'ok' if worst <= 1e-10 else 'FAIL'})")
        if worst > 1e-10:
            return 1
    if "--check-only" in flags:
        return 0
    opt = {a.split("=", 1)[0]: a.split("=", 1)[1] for a in flags if "=" in a}
    max_wall = opt.get("--max-wall-s", os.environ.get("GRANFLOW_SCIPY_MAX_WALL_S"))
    progress = opt.get("--progress-s", os.environ.get("GRANFLOW_SCIPY_PROGRESS_S"))
    res = integrate(m, pr, float(max_wall) if max_wall else None, float(progress) if progress else None)
    res["setup_time_s"] = setup
    with open(args[1], "w") as fh:
        json.dump(res, fh)
    print(f"scipy BDF: success={res['success']} wall={res['wall_time_s']:.3f}s setup={setup:.3f}s "
          f"steps={res['steps']} nfev={res['nfev']} njev={res['njev']} nlu={res['nlu']}")
    return 0 if res["success"] else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
