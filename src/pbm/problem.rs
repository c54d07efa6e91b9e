//! `Problem`: the discretised PBM built from a [`PbmConfig`] — grid, compartments, mechanisms, feed and initial
//! state — with the right-hand side and its analytic Jacobian (model.md §2.2):
//!
//! dF_c/dt = R_agg + R_brk + R_cons + F_{c−1}/τ_{c−1} − F_c/τ_c (feed for c = 1), likewise L_c (plus liquid
//! addition) and G_c (plus consolidation), and the accumulators of [`super::layout`].
use super::aggregation::{Aggregation, Mechanistic};
use super::breakage::Breakage;
use super::config::{AggregationModel, BreakageModel, ConsolidationModel, LiquidAddition, PbmConfig, Transport};
use super::error::PbmError;
use super::grid::Grid;
use super::initial::lump;
use super::layout::{JacStore, Layout, N_ACC};
use super::mechanism::{BlockMask, Content, Mechanism, Scratch, Site};
use super::sources::{Consolidation, Consolidations, LiquidSpray, POROSITY_CAP, feed, transport, transport_jac};
use crate::tables::{KernelField, KernelTable};
use std::sync::Arc;

#[derive(Debug, Clone)]
pub struct Problem {
    pub grid: Grid,
    pub layout: Layout,
    pub tau: Vec<f64>,
    pub series: bool,
    pub sg: f64,
    /// Solid and liquid densities (kg/m³), for the moisture in % w/w of the outputs.
    pub densities: (f64, f64),
    /// Feed rates per unknown of one compartment (3K).
    pub feed: Vec<f64>,
    pub y0: Vec<f64>,
    pub agg: Option<Aggregation>,
    pub brk: Option<Breakage>,
    pub cons: Consolidations,
    pub spray: Option<LiquidSpray>,
    /// The kernels of every cell per distinct table (index `of_comp[c]` for compartment `c`).
    pub fields: Vec<Arc<KernelField>>,
    pub of_comp: Vec<usize>,
    /// PBM cells outside the kernel tables' grids (their kernels come from the fitted fallbacks), summed over
    /// distinct tables.
    pub clamped_classes: usize,
}

/// Scratch space of one RHS/Jacobian evaluation.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    mechanisms: Scratch,
    /// The effective content of one compartment's unknowns.
    pos: Vec<f64>,
}

impl Problem {
    /// `tables`: none (analytic kernels), one shared by every compartment, or one per compartment (per screw
    /// element type, S1); tables that are the same object are mapped once.
    pub fn new(cfg: &PbmConfig, tables: &[&KernelTable]) -> Result<Self, PbmError> {
        let grid = Grid::new(&cfg.grid);
        Self::with_grid(cfg, grid, tables)
    }

    /// Like [`Problem::new`] on an explicit grid (the benchmark grids of §7.6 start at 0 with edges 1e-6·r^k).
    pub fn with_grid(cfg: &PbmConfig, grid: Grid, tables: &[&KernelTable]) -> Result<Self, PbmError> {
        cfg.validate().map_err(PbmError::InvalidConfig)?;
        let n_comp = cfg.compartments.len();
        let layout = Layout {
            n_comp,
            k: grid.n_cells(),
        };
        let sg = cfg.material.pore_saturation;
        let np = grid.n_porosity();
        if cfg.needs_kernel_table() && tables.is_empty() {
            return Err(PbmError::MissingKernelTable);
        }
        if tables.len() > 1 && tables.len() != n_comp {
            return Err(PbmError::BadKernelTable {
                reason: "give one kernel table or one per compartment",
            });
        }
        // Distinct tables (by identity) and the table index of every compartment.
        let mut distinct: Vec<&KernelTable> = Vec::new();
        let mut of_comp = vec![0; n_comp];
        if cfg.needs_kernel_table() {
            for (c, slot) in of_comp.iter_mut().enumerate() {
                let t = tables[c.min(tables.len() - 1)];
                *slot = match distinct.iter().position(|d| std::ptr::eq(*d, t)) {
                    Some(i) => i,
                    None => {
                        distinct.push(t);
                        distinct.len() - 1
                    }
                };
            }
        }
        // Every PBM cell's kernels: measured table entries where covered, fitted fallbacks elsewhere
        // (`tables::field`); no cell is silently given a zero rate.
        let points: Vec<(f64, f64)> = (0..grid.n_cells())
            .map(|c| (grid.pivots[c / np], grid.porosity_mid[c % np]))
            .collect();
        let mut mapped: Vec<Arc<KernelField>> = Vec::with_capacity(distinct.len());
        for t in &distinct {
            let nc = t.grid.n_classes();
            if nc == 0 || t.pairs.len() != nc * (nc + 1) / 2 || t.classes.len() != nc {
                return Err(PbmError::BadKernelTable {
                    reason: "pair/class counts do not match the table grid",
                });
            }
            mapped.push(Arc::new(KernelField::resolve(t, &points)?));
        }
        let clamped_classes = mapped.iter().map(|f| f.cells_outside).sum();
        let agg = match &cfg.aggregation {
            AggregationModel::None => None,
            model => {
                let mech = match model {
                    AggregationModel::Mechanistic(p) if !mapped.is_empty() => Some(Mechanistic {
                        params: p.clone(),
                        tables: mapped.clone(),
                        of_comp: of_comp.clone(),
                        material: cfg.material.clone(),
                    }),
                    _ => None,
                };
                let factor = cfg
                    .compartments
                    .iter()
                    .map(|c| match model {
                        AggregationModel::Mechanistic(p) => p.beta0 * c.aggregation_scale / c.holdup_volume_m3,
                        _ => c.aggregation_scale,
                    })
                    .collect();
                Some(Aggregation::new(model, cfg.scheme, &grid, factor, mech))
            }
        };
        let brk = match &cfg.breakage {
            BreakageModel::None => None,
            model => {
                let scales: Vec<f64> = cfg.compartments.iter().map(|c| c.breakage_scale).collect();
                Some(Breakage::new(
                    model,
                    cfg.scheme,
                    &grid,
                    &scales,
                    &mapped,
                    &of_comp,
                    &cfg.material,
                ))
            }
        };
        let cons = Consolidations(
            cfg.compartments
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let (rate, min_porosity) = match &cfg.consolidation {
                        ConsolidationModel::None => return None,
                        ConsolidationModel::Exponential(e) => (e.rate_per_s, e.min_porosity),
                        ConsolidationModel::Collisional(e) => {
                            let f = mapped.get(of_comp[i]).map_or(0.0, |f| mean_impact_frequency(f.table()));
                            (e.rate_per_impact * f, e.min_porosity)
                        }
                    };
                    Some(Consolidation {
                        rate: rate * c.consolidation_scale,
                        min_porosity,
                        sg,
                    })
                    .filter(|x| x.rate > 0.0)
                })
                .collect(),
        );
        let spray = match &cfg.liquid_addition {
            LiquidAddition::None => None,
            LiquidAddition::Constant(l) => Some(LiquidSpray {
                compartment: l.compartment - 1,
                start: l.start_s,
                end: l.end_s,
                rate: l.rate_m3_s,
            }),
        };
        let series = cfg.transport == Transport::Series;
        let feed = if series {
            lump(&cfg.feed, &grid, &cfg.material)
        } else {
            vec![0.0; layout.nb()]
        };
        let one = lump(&cfg.initial, &grid, &cfg.material);
        let mut y0 = vec![0.0; layout.n()];
        for c in 0..n_comp {
            y0[layout.comp(c)].copy_from_slice(&one);
        }
        Ok(Self {
            tau: cfg.compartments.iter().map(|c| c.residence_time_s).collect(),
            grid,
            layout,
            series,
            sg,
            densities: (cfg.material.solid_density_kg_m3, cfg.material.liquid_density_kg_m3),
            feed,
            y0,
            agg,
            brk,
            cons,
            spray,
            fields: mapped,
            of_comp,
            clamped_classes,
        })
    }

    pub fn n(&self) -> usize {
        self.layout.n()
    }

    /// The mechanisms in the order their rates are added (the order is part of the bit-identical results).
    fn mechanisms(&self) -> [Option<&dyn Mechanism>; 4] {
        [
            self.agg.as_ref().map(|m| m as &dyn Mechanism),
            self.brk.as_ref().map(|m| m as &dyn Mechanism),
            Some(&self.cons as &dyn Mechanism),
            self.spray.as_ref().map(|m| m as &dyn Mechanism),
        ]
    }

    /// The effective content of one compartment's unknowns `yc` seen by aggregation (see
    /// [`Problem::eval`]) written into `out`; `false` (and `out` untouched) when it equals `yc`.
    fn effective_content(&self, yc: &[f64], out: &mut Vec<f64>) -> bool {
        let np = self.grid.n_porosity();
        let r = POROSITY_CAP / (1.0 - POROSITY_CAP);
        let cap = |k: usize, f: f64| f.max(0.0) * r * self.grid.pivots[k / np];
        let differs = (0..self.layout.k).any(|k| {
            let (f, l, g) = (yc[3 * k], yc[3 * k + 1], yc[3 * k + 2]);
            let c = cap(k, f);
            f < 0.0 || l < 0.0 || g < 0.0 || l > c || g > c
        });
        if differs {
            out.clear();
            for k in 0..self.layout.k {
                let (f, l, g) = (yc[3 * k], yc[3 * k + 1], yc[3 * k + 2]);
                let c = cap(k, f);
                out.extend([f.max(0.0), l.clamp(0.0, c), g.clamp(0.0, c)]);
            }
        }
        differs
    }

    /// Times where the right-hand side changes discontinuously (liquid window edges).
    pub fn breakpoints(&self) -> Vec<f64> {
        self.spray
            .iter()
            .flat_map(|s| [s.start, s.end])
            .filter(|t| *t > 0.0)
            .collect()
    }

    /// dy/dt at regime time `t` (the window test uses it; nothing else depends on time).
    pub fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64], ws: &mut Workspace) {
        self.eval(t, y, dy, None, ws);
    }

    /// Jacobian ∂f/∂y into `jac` (rates written into `dy` as a by-product).
    pub fn jacobian(&self, t: f64, y: &[f64], dy: &mut [f64], jac: &mut JacStore, ws: &mut Workspace) {
        jac.clear();
        self.eval(t, y, dy, Some(jac), ws);
    }

    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64], mut jac: Option<&mut JacStore>, ws: &mut Workspace) {
        let l = self.layout;
        dy.iter_mut().for_each(|v| *v = 0.0);
        let (main, acc_dy) = dy.split_at_mut(l.n_main());
        let mut accs = [0.0; N_ACC];
        for c in 0..l.n_comp {
            let yc = &y[l.comp(c)];
            let (before, rest) = main.split_at_mut((c + 1) * l.nb());
            let dyc = &mut before[c * l.nb()..];
            let mut cj = jac.as_deref_mut().map(|j| j.comp(c));
            // Aggregation sees each cell's effective content: F⁺ = max(F, 0) and per-granule liquid
            // and gas between 0 and the pore volume of a granule of porosity POROSITY_CAP (L ∈ [0, F⁺ v_cap],
            // G likewise). A negative content (round-off of an empty cell, or a Newton iterate) is an empty
            // cell, and an empty cell carries no liquid or gas: every pair event rate is then
            // ≥ 0, the births collected in a cell have a mean volume inside the cell and bounded liquid and gas
            // per granule, so the cell-average split is continuous and conservative and its derivatives stay
            // bounded. Births and deaths come from the same effective state, so the operators stay exactly
            // conservative. Physical states (F ≥ 0, porosity below the cap) are unchanged.
            // The Jacobian is ∂f/∂y⁺ at y⁺ (the positive-side derivative): with the exact derivative of max a
            // negative entry's column would be zero, and a Newton matrix built where a nearly empty cell is
            // slightly negative would lack that cell's death rate (h·D ≫ 1 for large granules) and diverge as
            // soon as the cell turns positive; the positive-side slope can only slow the contraction there.
            // Breakage, consolidation and liquid addition see the raw content (each says why in its
            // `Mechanism::apply`).
            let Workspace { mechanisms, pos } = &mut *ws;
            let effective: &[f64] = if self.effective_content(yc, pos) { pos } else { yc };
            let content = Content { raw: yc, effective };
            for (slot, m) in self.mechanisms().into_iter().enumerate() {
                let Some(m) = m else { continue };
                let at = Site {
                    c,
                    t,
                    grid: &self.grid,
                    sg: self.sg,
                    slot,
                };
                m.apply(at, content, dyc, &mut accs, cj.as_mut(), mechanisms);
            }
            if self.series {
                if c == 0 {
                    feed(&self.grid, &self.feed, dyc, &mut accs);
                }
                let last = c + 1 == l.n_comp;
                let next = if last { None } else { Some(&mut rest[..l.nb()]) };
                transport(&self.grid, self.tau[c], last, yc, dyc, next, &mut accs);
                if let Some(j) = cj.as_mut() {
                    transport_jac(&self.grid, self.tau[c], last, j);
                }
                if let (false, Some(j)) = (last, jac.as_deref_mut()) {
                    let mut nj = j.comp(c + 1);
                    for r in 0..l.nb() {
                        nj.upstream(r, 1.0 / self.tau[c]);
                    }
                }
            }
        }
        acc_dy.copy_from_slice(&accs);
    }

    /// Structural non-zeros of the 3K × 3K block of compartment `c` (row-major mask), a superset of every entry
    /// the Jacobian can write for any state: the diagonal (transport) and the union of the mechanisms' patterns.
    pub fn block_mask(&self, c: usize) -> Vec<bool> {
        let mut mask = BlockMask::new(self.layout.k);
        for m in self.mechanisms().into_iter().flatten() {
            m.pattern(c, &self.grid, &mut mask);
        }
        mask.into_vec()
    }
}

/// Particle-weighted mean impact frequency per granule of a kernel table (particle and wall impacts, 1/s): the
/// collision frequency that drives [`ConsolidationModel::Collisional`]. `impact_freq_per_s` already counts wall
/// impacts (`wall_impact_freq_per_s` is their share), so they are not added again.
pub fn mean_impact_frequency(t: &KernelTable) -> f64 {
    let (mut w, mut f) = (0.0, 0.0);
    for c in &t.classes {
        w += c.particles_mean;
        f += c.particles_mean * c.impact_freq_per_s;
    }
    if w > 0.0 { f / w } else { 0.0 }
}
