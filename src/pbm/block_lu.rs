//! Block forward substitution for the Newton matrix M = I − γh J.
//!
//! Every operator of the model keeps M block lower triangular when the unknowns are ordered compartment by
//! compartment (series transport only feeds downstream) and, inside a compartment, number before liquid before
//! gas: number rows depend on numbers only, liquid rows on numbers and liquid, gas rows on all three (the masks of
//! [`Problem::block_mask`]); the 16 accumulator rows depend on everything and nothing depends on them. So
//! M x = b is solved exactly by factorising only the diagonal blocks — one K × K block per compartment and
//! quantity (K cells), each a faer dense LU with partial pivoting when the block is full (aggregation couples every
//! cell to every cell) or a sparse LU with its symbolic analysis done once otherwise — and substituting forward:
//!
//! x_{c,q} = M_{cq,cq}⁻¹ (b_{c,q} − Σ_{q' < q} M_{cq,cq'} x_{c,q'} − M_{cq,(c−1)q} x_{c−1,q}),
//! x_acc = b_acc − Σ M_{acc,·} x.
//!
//! Against one LU of the whole 3K-per-compartment matrix this cuts the dense factorisation work by about 3³/3 = 9
//! (three K-blocks instead of one 3K-block) and removes the fill-in of the off-diagonal blocks; the blocks are
//! factorised in parallel with rayon (each block's LU is independent, so results do not depend on the thread
//! count). When a configuration breaks the triangular structure, [`BlockLu::try_new`] returns `None` and the
//! integrator falls back to the global sparse LU of [`super::sparsity`].
use super::layout::{JacStore, Layout, N_ACC};
use super::linear::{DenseLu, LinearError, SparseLu};
use super::problem::Problem;
use rayon::prelude::*;

/// Blocks whose stored fraction of the K² entries is above this are factorised by the dense LU (aggregation
/// makes the number block full); sparser ones (breakage within a porosity bin, transport only) by the sparse LU.
pub const DENSE_FILL: f64 = 0.2;

/// One diagonal block: the CSC pattern over the K cells, where each entry's Jacobian value is stored, and its LU.
struct Block {
    /// Index into `JacStore::vals` of every stored entry.
    src: Vec<usize>,
    /// Position of the diagonal entry of every column.
    diag: Vec<usize>,
    lu: BlockSolver,
}

enum BlockSolver {
    Sparse(Box<SparseLu>),
    Dense {
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        lu: DenseLu,
    },
}

impl BlockSolver {
    fn factor(&mut self, vals: &[f64]) -> Result<(), LinearError> {
        match self {
            BlockSolver::Sparse(lu) => lu.factor(vals),
            BlockSolver::Dense { col_ptr, row_idx, lu } => lu.factor(col_ptr, row_idx, vals),
        }
    }
    fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), LinearError> {
        match self {
            BlockSolver::Sparse(lu) => lu.solve_in_place(rhs),
            BlockSolver::Dense { lu, .. } => lu.solve_in_place(rhs),
        }
    }
}

/// The block-triangular Newton solver of one grid and mechanism set.
/// One off-diagonal block M_{cq,cq'} = −γh J_{cq,cq'} of a compartment, dense row-major.
struct OffBlock {
    q: usize,
    qp: usize,
    vals: Vec<f64>,
}

pub struct BlockLu {
    layout: Layout,
    series: bool,
    /// Block of compartment c and quantity q at `c * 3 + q`.
    blocks: Vec<Block>,
    /// Per compartment and row quantity q: the strictly lower entries between quantities, (local row, local
    /// column).
    lower: Vec<[Vec<(u32, u32)>; 3]>,
    /// Per compartment: the non-empty off-diagonal blocks (q, q' < q) of −γh J as dense row-major K × K
    /// matrices, copied at each factorisation so every solve reads them contiguously (the interleaved Jacobian
    /// store uses one value in three of every cache line it touches).
    off: Vec<Vec<OffBlock>>,
    /// γh of the latest factorisation.
    gh: f64,
    vals: Vec<f64>,
}

impl std::fmt::Debug for BlockLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "BlockLu {{ blocks: {}, nnz: {} }}", self.blocks.len(), self.nnz())
    }
}

impl BlockLu {
    /// The block solver of `p`, or `None` when some operator couples a quantity to a later one (upper entries).
    pub fn try_new(p: &Problem) -> Option<Result<Self, LinearError>> {
        let l = p.layout;
        let nb = l.nb();
        let mut blocks = Vec::with_capacity(3 * l.n_comp);
        let mut lower = Vec::with_capacity(l.n_comp);
        for c in 0..l.n_comp {
            let mask = p.block_mask(c);
            let mut low: [Vec<(u32, u32)>; 3] = Default::default();
            for r in 0..nb {
                for j in 0..nb {
                    if !mask[r * nb + j] {
                        continue;
                    }
                    match (r % 3).cmp(&(j % 3)) {
                        std::cmp::Ordering::Less => return None,
                        std::cmp::Ordering::Greater => low[r % 3].push((r as u32, j as u32)),
                        std::cmp::Ordering::Equal => {}
                    }
                }
            }
            lower.push(low);
            for q in 0..3 {
                blocks.push(Self::block(&mask, l, c, q));
            }
        }
        let blocks: Result<Vec<Block>, LinearError> = blocks.into_iter().collect();
        let off = lower
            .iter()
            .map(|low| {
                let mut v = Vec::new();
                for (q, entries) in low.iter().enumerate() {
                    for qp in 0..q {
                        if entries.iter().any(|&(_, j)| j as usize % 3 == qp) {
                            v.push(OffBlock {
                                q,
                                qp,
                                vals: vec![0.0; l.k * l.k],
                            });
                        }
                    }
                }
                v
            })
            .collect();
        Some(blocks.map(|blocks| Self {
            layout: l,
            series: p.series,
            blocks,
            lower,
            off,
            gh: 0.0,
            vals: Vec::new(),
        }))
    }

    fn block(mask: &[bool], l: Layout, c: usize, q: usize) -> Result<Block, LinearError> {
        let (k, nb) = (l.k, l.nb());
        let mut col_ptr = Vec::with_capacity(k + 1);
        let mut row_idx = Vec::new();
        let mut src = Vec::new();
        let mut diag = vec![0; k];
        col_ptr.push(0);
        for b in 0..k {
            let j = 3 * b + q;
            for a in 0..k {
                let r = 3 * a + q;
                if mask[r * nb + j] {
                    if a == b {
                        diag[b] = row_idx.len();
                    }
                    row_idx.push(a);
                    src.push(c * nb * nb + r * nb + j);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let lu = if src.len() as f64 > DENSE_FILL * (k * k) as f64 {
            BlockSolver::Dense {
                col_ptr,
                row_idx,
                lu: DenseLu::new(k),
            }
        } else {
            BlockSolver::Sparse(Box::new(SparseLu::try_new(k, col_ptr, row_idx)?))
        };
        Ok(Block { src, diag, lu })
    }

    /// Stored entries of the diagonal blocks.
    pub fn nnz(&self) -> usize {
        self.blocks.iter().map(|b| b.src.len()).sum()
    }

    /// Diagonal blocks factorised densely.
    #[cfg(test)]
    pub fn dense_blocks(&self) -> usize {
        self.blocks
            .iter()
            .filter(|b| matches!(b.lu, BlockSolver::Dense { .. }))
            .count()
    }

    /// Numeric LU of every diagonal block of I − γh J (in parallel; each block independently).
    pub fn factor(&mut self, jac: &JacStore, gh: f64) -> Result<(), LinearError> {
        self.gh = gh;
        let (k, nb) = (self.layout.k, self.layout.nb());
        self.off
            .par_iter_mut()
            .zip(self.lower.par_iter())
            .enumerate()
            .for_each(|(c, (offs, low))| {
                let jb = c * nb * nb;
                for ob in offs.iter_mut() {
                    ob.vals.iter_mut().for_each(|v| *v = 0.0);
                    for &(row, col) in &low[ob.q] {
                        let (row, col) = (row as usize, col as usize);
                        if col % 3 == ob.qp {
                            ob.vals[(row / 3) * k + col / 3] = -gh * jac.vals[jb + row * nb + col];
                        }
                    }
                }
            });
        self.blocks.par_iter_mut().try_for_each_init(Vec::new, |vals, b| {
            vals.clear();
            vals.extend(b.src.iter().map(|&s| -gh * jac.vals[s]));
            for &d in &b.diag {
                vals[d] += 1.0;
            }
            b.lu.factor(vals)
        })
    }

    /// Solves (I − γh J) x = b in place by block forward substitution with the latest factorisation.
    pub fn solve_in_place(&mut self, jac: &JacStore, rhs: &mut [f64]) -> Result<(), LinearError> {
        let l = self.layout;
        let (k, nb, nm) = (l.k, l.nb(), l.n_main());
        let gh = self.gh;
        let t0 = JacStore::transport_offset(l);
        let mut buf = std::mem::take(&mut self.vals);
        buf.resize(2 * k, 0.0);
        let (r, xp) = buf.split_at_mut(k);
        for c in 0..l.n_comp {
            let base = c * nb;
            for q in 0..3 {
                // b_q −= M_{q,q'} x_{q'} for the solved quantities q' < q (dense, contiguous).
                for ob in self.off[c].iter().filter(|o| o.q == q) {
                    for (b, x) in xp.iter_mut().enumerate() {
                        *x = rhs[base + 3 * b + ob.qp];
                    }
                    for (a, row) in ob.vals.chunks_exact(k).enumerate() {
                        let s: f64 = row.iter().zip(xp.iter()).map(|(m, x)| m * x).sum();
                        rhs[base + 3 * a + q] -= s;
                    }
                }
                if self.series && c > 0 {
                    for a in 0..k {
                        let j = 3 * a + q;
                        rhs[base + j] += gh * jac.vals[t0 + base + j] * rhs[base - nb + j];
                    }
                }
                for a in 0..k {
                    r[a] = rhs[base + 3 * a + q];
                }
                self.blocks[c * 3 + q].lu.solve_in_place(r)?;
                for a in 0..k {
                    rhs[base + 3 * a + q] = r[a];
                }
            }
        }
        self.vals = buf;
        let a0 = JacStore::acc_offset(l);
        for a in 0..N_ACC {
            let row = &jac.vals[a0 + a * nm..a0 + (a + 1) * nm];
            let s: f64 = row.iter().zip(&rhs[..nm]).map(|(j, x)| j * x).sum();
            rhs[nm + a] += gh * s;
        }
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(LinearError::NonFinite)
        }
    }
}

/// The linear solver of the Newton iterations: block forward substitution when the structure allows it, else one
/// sparse LU of the whole matrix.
pub enum NewtonLinear {
    Block(Box<BlockLu>),
    Global(Box<GlobalLu>),
}

/// One sparse LU of the whole Newton matrix on the pattern of [`super::sparsity`].
pub struct GlobalLu {
    pattern: super::sparsity::Pattern,
    lu: SparseLu,
    vals: Vec<f64>,
}

impl NewtonLinear {
    pub fn new(p: &Problem) -> Result<Self, LinearError> {
        match BlockLu::try_new(p) {
            Some(b) => b.map(|b| NewtonLinear::Block(Box::new(b))),
            None => Self::global(p),
        }
    }

    /// One sparse LU of the whole Newton matrix (the fallback, and the comparison in the benchmarks).
    pub fn global(p: &Problem) -> Result<Self, LinearError> {
        let pattern = super::sparsity::Pattern::new(p);
        let lu = SparseLu::try_new(p.n(), pattern.col_ptr.clone(), pattern.row_idx.clone())?;
        Ok(NewtonLinear::Global(Box::new(GlobalLu {
            pattern,
            lu,
            vals: Vec::new(),
        })))
    }

    /// Stored entries of the matrices that are factorised.
    pub fn nnz(&self) -> usize {
        match self {
            NewtonLinear::Block(b) => b.nnz(),
            NewtonLinear::Global(g) => g.pattern.nnz(),
        }
    }

    pub fn factor(&mut self, jac: &JacStore, gh: f64) -> Result<(), LinearError> {
        match self {
            NewtonLinear::Block(b) => b.factor(jac, gh),
            NewtonLinear::Global(g) => {
                let GlobalLu { pattern, lu, vals } = g.as_mut();
                pattern.fill(jac, gh, vals);
                lu.factor(vals)
            }
        }
    }

    pub fn solve_in_place(&mut self, jac: &JacStore, rhs: &mut [f64]) -> Result<(), LinearError> {
        match self {
            NewtonLinear::Block(b) => b.solve_in_place(jac, rhs),
            NewtonLinear::Global(g) => g.lu.solve_in_place(rhs),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::problem::{Problem, Workspace};
    use super::super::sparsity::Pattern;
    use super::*;
    use crate::pbm::PbmConfig;

    /// The block solver and the global sparse LU give the same Newton correction on the twin-screw problem
    /// (aggregation, breakage, consolidation, liquid addition, series transport) to 1e-10 relative.
    #[test]
    fn block_solve_matches_the_global_sparse_lu() {
        let mut cfg = PbmConfig::default();
        cfg.grid.n_size = 10;
        cfg.grid.ratio = 2f64.powf(19.0 / 8.0);
        cfg.grid.porosity_edges = vec![0.15, 0.35, 0.55, 0.75];
        let p = Problem::new(&cfg, &[]).expect("problem");
        let mut y = p.y0.clone();
        let l = p.layout;
        for c in 0..l.n_comp {
            for (v, f) in y[l.comp(c)].iter_mut().zip(&p.feed) {
                *v += (1.0 + c as f64) * f;
            }
        }
        let n = p.n();
        let (mut jac, mut ws, mut f) = (JacStore::new(l), Workspace::default(), vec![0.0; n]);
        p.jacobian(1.0, &y, &mut f, &mut jac, &mut ws);
        let gh = 0.3;
        let pattern = Pattern::new(&p);
        let mut global = SparseLu::try_new(n, pattern.col_ptr.clone(), pattern.row_idx.clone()).expect("pattern");
        let mut vals = Vec::new();
        pattern.fill(&jac, gh, &mut vals);
        global.factor(&vals).expect("global LU");
        let mut block = BlockLu::try_new(&p).expect("triangular").expect("blocks");
        block.factor(&jac, gh).expect("block LU");
        let b: Vec<f64> = (0..n)
            .map(|i| 1.0 + (i % 7) as f64 * 0.25 - (i % 3) as f64 * 0.5)
            .collect();
        let (mut x1, mut x2) = (b.clone(), b.clone());
        global.solve_in_place(&mut x1).expect("global solve");
        block.solve_in_place(&jac, &mut x2).expect("block solve");
        let scale = x1.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let worst = x1.iter().zip(&x2).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst <= 1e-10 * scale, "max |Δx| = {worst:e} (scale {scale:e})");
        assert!(block.nnz() < pattern.nnz());
        // Aggregation fills every number, liquid and gas block: all 3 per compartment are factorised densely.
        assert_eq!(block.dense_blocks(), 3 * l.n_comp);
    }
}
