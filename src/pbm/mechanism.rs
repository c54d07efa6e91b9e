//! The rate processes acting inside one compartment — aggregation, breakage, consolidation, liquid addition —
//! behind one trait: each keeps its rate terms, its Jacobian terms and its Jacobian's structural pattern in its
//! own file, and [`super::problem::Problem`] applies them in a fixed order. (Transport couples a compartment to
//! the next one and stays with the problem.) A new mechanism is one file implementing [`Mechanism`], its model
//! in [`super::config`] and one entry in `Problem::mechanisms`.
use super::grid::Grid;
use super::layout::{CompJac, N_ACC, QF, QG, QL};
use std::any::Any;

/// Where a mechanism is applied: compartment `c` at regime time `t` on `grid`; `slot` is the mechanism's index in
/// the problem's list (its scratch space in [`Scratch`]); `sg` is the pore saturation S_g of the material.
#[derive(Clone, Copy)]
pub struct Site<'a> {
    pub c: usize,
    pub t: f64,
    pub grid: &'a Grid,
    pub sg: f64,
    pub slot: usize,
}

/// One compartment's unknowns (3K): as integrated (`raw`, possibly slightly negative in a nearly empty cell) and
/// the effective content of `Problem::eval` (F⁺ and per-granule liquid and gas in range). A mechanism uses the
/// one its rates are defined on and says why.
#[derive(Clone, Copy)]
pub struct Content<'a> {
    pub raw: &'a [f64],
    pub effective: &'a [f64],
}

/// Scratch space of the mechanisms of one evaluation, one typed slot per mechanism (created on first use).
#[derive(Default)]
pub struct Scratch(Vec<Option<Box<dyn Any + Send>>>);

impl Scratch {
    /// The scratch of `slot`, of the type the mechanism asks for.
    pub fn get<T: Default + Send + 'static>(&mut self, slot: usize) -> &mut T {
        if self.0.len() <= slot {
            self.0.resize_with(slot + 1, || None);
        }
        let entry = &mut self.0[slot];
        if !entry.as_ref().is_some_and(|b| b.is::<T>()) {
            *entry = Some(Box::new(T::default()));
        }
        match entry.as_mut().and_then(|b| b.downcast_mut::<T>()) {
            Some(t) => t,
            None => unreachable!("the slot was just filled with a T"),
        }
    }
}

impl std::fmt::Debug for Scratch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Scratch({} slots)", self.0.len())
    }
}

impl Clone for Scratch {
    /// Scratch carries no state between evaluations: a clone starts empty.
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Structural non-zeros of one compartment's 3K × 3K Jacobian block (row-major).
pub struct BlockMask {
    nb: usize,
    m: Vec<bool>,
}

impl BlockMask {
    /// The mask of a block of `k` cells with its diagonal set.
    pub fn new(k: usize) -> Self {
        let nb = 3 * k;
        let mut m = vec![false; nb * nb];
        for r in 0..nb {
            m[r * nb + r] = true;
        }
        Self { nb, m }
    }

    pub fn set(&mut self, row: usize, col: usize) {
        self.m[row * self.nb + col] = true;
    }

    /// Every cell pair (a, b) — or only pairs in the same porosity bin (`np` bins) — couples number to number,
    /// liquid and gas, liquid to liquid and gas to gas: the pattern of a pair process that moves granules with
    /// their liquid and gas.
    pub fn set_pairs(&mut self, k: usize, np: usize, same_bin: bool) {
        for a in 0..k {
            for b in 0..k {
                if same_bin && a % np != b % np {
                    continue;
                }
                for (r, col) in [(QF, QF), (QL, QF), (QL, QL), (QG, QF), (QG, QG)] {
                    self.set(3 * a + r, 3 * b + col);
                }
            }
        }
    }

    pub fn into_vec(self) -> Vec<bool> {
        self.m
    }
}

/// A rate process inside one compartment. `apply` adds its rates to `dy` (3K, the compartment's unknowns), its
/// contributions to the accumulators (so that the extended state is conserved exactly), and, when `jac` is given,
/// its Jacobian; `pattern` marks every block entry that Jacobian can write for any state.
pub trait Mechanism: std::fmt::Debug + Send + Sync {
    fn apply(
        &self,
        at: Site<'_>,
        y: Content<'_>,
        dy: &mut [f64],
        accs: &mut [f64; N_ACC],
        jac: Option<&mut CompJac<'_>>,
        ws: &mut Scratch,
    );

    fn pattern(&self, c: usize, grid: &Grid, mask: &mut BlockMask);
}
