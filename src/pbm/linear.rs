//! The only faer import of the crate: sparse LU with the symbolic analysis done once per pattern and a numeric
//! refactorisation per Newton setup (`SymbolicLu::try_new` then `Lu::try_new_with_symbolic`). Failures are error
//! values (never panics) so the integrator can reject the step and shrink h.
use faer::MatMut;
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Lu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};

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

#[cfg(test)]
mod tests {
    use super::*;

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
