//! LIGGGHTS-PUBLIC 3.8 (Debian `liggghts`): what works and why the shear box is refused.
//!
//! Checked on this machine image (anchors.md §E): with a periodic **triclinic** box LIGGGHTS 3.8 creates no
//! ghost particles (`Nghost 0`), silently loses atoms and hangs under `mpirun -np 2`, so the Lees–Edwards box
//! (`fix deform … xy … remap v`, inherited from LAMMPS) cannot run. Its other pieces do work — mesh walls from
//! STL (`fix mesh/surface` + `fix move/mesh rotate`), `compute pair/gran/local` + `dump local`, and the cohesion
//! models `sjkr`, `sjkr2`, `easo/capillary/viscous`, `washino/capillary/viscous` — which makes it the candidate
//! engine for the kneading-zone scene (mesh walls) once that scene exists. The contact law would map as
//! `pair_style gran model hooke tangential history` with `fix property/global` Young's modulus, Poisson ratio,
//! restitution, friction and `characteristicVelocity` (granflow's Hooke law is the LIGGGHTS one, so no
//! conversion is needed), `hard_particles yes` for E > 1e9 Pa in SI units.

/// The refusal message for `engine = "liggghts"` on the shear box.
pub use crate::dem::engine::SHEAR_BOX_REFUSAL;
