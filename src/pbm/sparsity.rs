//! The Jacobian sparsity pattern, built once per grid and mechanism set: the structural block mask of each
//! compartment, the transport coupling to the next compartment and the dense accumulator rows, in CSC order.
//! `fill` writes the values of the Newton iteration matrix I − γh J onto it.
use super::layout::{JacStore, N_ACC};
use super::problem::Problem;

#[derive(Debug, Clone)]
pub struct Pattern {
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
    /// Index into `JacStore::vals` of every stored entry (`usize::MAX`: structurally zero, diagonal only).
    src: Vec<usize>,
    /// Position of the diagonal entry of every column.
    diag: Vec<usize>,
}

impl Pattern {
    pub fn new(p: &Problem) -> Self {
        let l = p.layout;
        let (nb, nm, n) = (l.nb(), l.n_main(), l.n());
        let t0 = JacStore::transport_offset(l);
        let a0 = JacStore::acc_offset(l);
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut src = Vec::new();
        let mut diag = vec![0; n];
        col_ptr.push(0);
        for c in 0..l.n_comp {
            let mask = p.block_mask(c);
            for j in 0..nb {
                let gcol = c * nb + j;
                for r in 0..nb {
                    if mask[r * nb + j] {
                        if r == j {
                            diag[gcol] = row_idx.len();
                        }
                        row_idx.push(c * nb + r);
                        src.push(c * nb * nb + r * nb + j);
                    }
                }
                if p.series && c + 1 < l.n_comp {
                    row_idx.push((c + 1) * nb + j);
                    src.push(t0 + (c + 1) * nb + j);
                }
                for a in 0..N_ACC {
                    row_idx.push(nm + a);
                    src.push(a0 + a * nm + gcol);
                }
                col_ptr.push(row_idx.len());
            }
        }
        for a in 0..N_ACC {
            diag[nm + a] = row_idx.len();
            row_idx.push(nm + a);
            src.push(usize::MAX);
            col_ptr.push(row_idx.len());
        }
        Self {
            col_ptr,
            row_idx,
            src,
            diag,
        }
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Values of I − γh J on the pattern.
    pub fn fill(&self, jac: &JacStore, gamma_h: f64, out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.src
                .iter()
                .map(|&s| if s == usize::MAX { 0.0 } else { -gamma_h * jac.vals[s] }),
        );
        for &d in &self.diag {
            out[d] += 1.0;
        }
    }

    #[cfg(test)]
    /// True when every non-zero of `jac` lies on the pattern (a consistency check used by the tests).
    pub fn covers(&self, jac: &JacStore) -> bool {
        let mut seen = vec![false; jac.vals.len()];
        for &s in &self.src {
            if s != usize::MAX {
                seen[s] = true;
            }
        }
        jac.vals.iter().zip(&seen).all(|(v, s)| *s || *v == 0.0)
    }
}
