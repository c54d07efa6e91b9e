//! The only faer import of the crate: sparse LU with the symbolic analysis done once per pattern and a numeric
//! refactorisation per Newton setup (`SymbolicLu::try_new` then `Lu::try_new_with_symbolic`), and a dense LU with
//! partial pivoting for blocks whose fill is high (faer's blocked `lu_in_place`, sequential inside a block so the
//! result does not depend on the thread count; blocks run in parallel one level up). Failures are error values
//! (never panics) so the integrator can reject the step and shrink h.
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor as pp_factor, solve as pp_solve};
use faer::linalg::solvers::Solve;
use faer::perm::PermRef;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Mat, MatMut, Par};

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LinearError {
    #[error("symbolic LU analysis failed")]
    Symbolic,
    #[error("numeric LU factorisation failed (singular matrix)")]
    Numeric,
    #[error("no numeric factorisation available")]
    NotFactored,
    #[error("LU solve produced a non-finite value (singular matrix)")]
    NonFinite,
}

/// A square sparse matrix pattern (CSC, sorted row indices) with its symbolic LU and the latest numeric LU.
pub struct SparseLu {
    n: usize,
    symbolic: SymbolicSparseColMat<usize>,
    sym_lu: SymbolicLu<usize>,
    lu: Option<Lu<usize, f64>>,
}

impl std::fmt::Debug for SparseLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "SparseLu {{ n: {}, nnz: {}, factored: {} }}",
            self.n,
            self.symbolic.row_idx().len(),
            self.lu.is_some()
        )
    }
}

impl SparseLu {
    pub fn try_new(n: usize, col_ptr: Vec<usize>, row_idx: Vec<usize>) -> Result<Self, LinearError> {
        if col_ptr.len() != n + 1 || col_ptr.last() != Some(&row_idx.len()) || row_idx.iter().any(|&r| r >= n) {
            return Err(LinearError::Symbolic);
        }
        let symbolic = SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx);
        let sym_lu = SymbolicLu::try_new(symbolic.as_ref()).map_err(|_| LinearError::Symbolic)?;
        Ok(Self {
            n,
            symbolic,
            sym_lu,
            lu: None,
        })
    }

    /// Numeric LU of the matrix with `values` on the stored pattern.
    pub fn factor(&mut self, values: &[f64]) -> Result<(), LinearError> {
        self.lu = None;
        if values.len() != self.symbolic.row_idx().len() || values.iter().any(|v| !v.is_finite()) {
            return Err(LinearError::Numeric);
        }
        let a = SparseColMatRef::new(self.symbolic.as_ref(), values);
        let lu = Lu::try_new_with_symbolic(self.sym_lu.clone(), a).map_err(|_| LinearError::Numeric)?;
        self.lu = Some(lu);
        Ok(())
    }

    /// Solves A x = b in place with the latest factorisation.
    pub fn solve_in_place(&self, rhs: &mut [f64]) -> Result<(), LinearError> {
        let lu = self.lu.as_ref().ok_or(LinearError::NotFactored)?;
        let n = self.n;
        lu.solve_in_place(MatMut::from_column_major_slice_mut(rhs, n, 1));
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(LinearError::NonFinite)
        }
    }
}

/// Dense LU with partial pivoting of an n × n matrix given on a CSC pattern (missing entries are zero).
pub struct DenseLu {
    n: usize,
    lu: Mat<f64>,
    perm: Vec<usize>,
    perm_inv: Vec<usize>,
    buf: MemBuffer,
    factored: bool,
}

impl std::fmt::Debug for DenseLu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "DenseLu {{ n: {}, factored: {} }}", self.n, self.factored)
    }
}

impl DenseLu {
    pub fn new(n: usize) -> Self {
        let req = pp_factor::lu_in_place_scratch::<usize, f64>(n, n, Par::Seq, Default::default())
            .or(pp_solve::solve_in_place_scratch::<usize, f64>(n, 1, Par::Seq));
        Self {
            n,
            lu: Mat::zeros(n, n),
            perm: vec![0; n],
            perm_inv: vec![0; n],
            buf: MemBuffer::new(req),
            factored: false,
        }
    }

    /// Factorises the matrix with `values` on the CSC pattern (`col_ptr`, `row_idx`).
    pub fn factor(&mut self, col_ptr: &[usize], row_idx: &[usize], values: &[f64]) -> Result<(), LinearError> {
        self.factored = false;
        if values.iter().any(|v| !v.is_finite()) || col_ptr.len() != self.n + 1 {
            return Err(LinearError::Numeric);
        }
        for j in 0..self.n {
            let col = self.lu.col_as_slice_mut(j);
            col.iter_mut().for_each(|v| *v = 0.0);
            for e in col_ptr[j]..col_ptr[j + 1] {
                col[row_idx[e]] = values[e];
            }
        }
        pp_factor::lu_in_place(
            self.lu.as_mut(),
            &mut self.perm,
            &mut self.perm_inv,
            Par::Seq,
            MemStack::new(&mut self.buf),
            Default::default(),
        );
        // Partial pivoting never stops; a zero or non-finite pivot is a singular matrix.
        if (0..self.n).any(|i| {
            let u = self.lu[(i, i)];
            u == 0.0 || !u.is_finite()
        }) {
            return Err(LinearError::Numeric);
        }
        self.factored = true;
        Ok(())
    }

    /// Solves A x = b in place with the latest factorisation.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) -> Result<(), LinearError> {
        if !self.factored {
            return Err(LinearError::NotFactored);
        }
        let n = self.n;
        let perm = PermRef::new_checked(&self.perm, &self.perm_inv, n);
        pp_solve::solve_in_place_with_conj(
            self.lu.as_ref(),
            self.lu.as_ref(),
            perm,
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.buf),
        );
        if rhs.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(LinearError::NonFinite)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_lu_solves_with_pivoting_and_reports_singularity() {
        // [[0, 1, 2], [3, 0, 1], [1, 1, 0]] needs a row exchange; CSC with every entry stored.
        let col_ptr = [0, 3, 6, 9];
        let row_idx = [0, 1, 2, 0, 1, 2, 0, 1, 2];
        let vals = [0.0, 3.0, 1.0, 1.0, 0.0, 1.0, 2.0, 1.0, 0.0];
        let mut lu = DenseLu::new(3);
        lu.factor(&col_ptr, &row_idx, &vals).expect("factor");
        // x = (1, 2, 3): b = (0+2+6, 3+0+3, 1+2+0).
        let mut b = [8.0, 6.0, 3.0];
        lu.solve_in_place(&mut b).expect("solve");
        for (x, want) in b.iter().zip([1.0, 2.0, 3.0]) {
            assert!((x - want).abs() < 1e-14, "{b:?}");
        }
        let singular = [1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0];
        assert!(lu.factor(&col_ptr, &row_idx, &singular).is_err());
    }

    #[test]
    fn solves_a_small_system_and_reports_singularity() {
        // [[4, 1], [2, 3]] in CSC: col 0 rows (0, 1) = (4, 2); col 1 rows (0, 1) = (1, 3).
        let mut lu = SparseLu::try_new(2, vec![0, 2, 4], vec![0, 1, 0, 1]).expect("pattern");
        lu.factor(&[4.0, 2.0, 1.0, 3.0]).expect("factor");
        let mut b = [6.0, 8.0];
        lu.solve_in_place(&mut b).expect("solve");
        assert!((b[0] - 1.0).abs() < 1e-14 && (b[1] - 2.0).abs() < 1e-14, "{b:?}");
        let singular = lu
            .factor(&[1.0, 2.0, 1.0, 2.0])
            .and_then(|()| lu.solve_in_place(&mut [1.0, 1.0]));
        assert!(singular.is_err());
    }
}
