//! Verlet neighbour list built from a cell list, correct for polydisperse radii and Lees–Edwards images.
//!
//! Cells have edge ≥ r_c = d_max + range + skin (the largest possible pair cutoff), so all partners of a particle
//! lie in the 3 × 3 layers around its cell; across the shear planes the search window along z is centred on the
//! image-shifted coordinate z ± s. A pair (i < j) is listed when its minimum-image distance is below
//! r_i + r_j + range + skin. The list is rebuilt when 2 max|Δ_pec| + |γ| r_c T > skin, where Δ_pec is each
//! particle's displacement relative to the imposed flow since the last build and T the time since then (the affine
//! term bounds the relative drift of a pair under shear). Contact state lives in `slots`, parallel to `pairs`, and
//! is carried over by a merge of the two sorted lists; live contacts are always kept.
use rayon::prelude::*;

use super::boundary::LeesEdwardsBox;
use super::contacts::Contact;
use super::particles::Particles;
use super::vec3::Vec3;

#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    /// Candidate pairs (i, j), i < j, sorted.
    pub pairs: Vec<[u32; 2]>,
    /// Live contact of each pair, if any.
    pub slots: Vec<Option<Contact>>,
    /// Peculiar displacement of each particle since the last build (m).
    pub disp: Vec<Vec3>,
    /// Time since the last build (s).
    pub since_build: f64,
    pub skin: f64,
    /// Extra interaction range of the contact law (m).
    pub range: f64,
    pub builds: u64,
}

impl NeighborList {
    pub fn new(skin: f64, range: f64, n: usize) -> Self {
        Self {
            skin,
            range,
            disp: vec![Vec3::ZERO; n],
            ..Default::default()
        }
    }

    /// Largest pair cutoff for the given store (m).
    pub fn cutoff(&self, p: &Particles) -> f64 {
        2.0 * p.max_radius() + self.range + self.skin
    }

    pub fn needs_rebuild(&self, p: &Particles, bx: &LeesEdwardsBox) -> bool {
        let max2 = self.disp.par_iter().map(|d| d.norm2()).reduce(|| 0.0, f64::max);
        self.needs_rebuild_at(max2, p, bx)
    }

    /// [`Self::needs_rebuild`] given the largest squared peculiar displacement `max_disp2` (m²).
    pub fn needs_rebuild_at(&self, max_disp2: f64, p: &Particles, bx: &LeesEdwardsBox) -> bool {
        2.0 * max_disp2.sqrt() + bx.shear_rate.abs() * self.cutoff(p) * self.since_build > self.skin
    }

    /// Rebuilds the pair list for the current positions, keeping all live contacts.
    pub fn build(&mut self, p: &Particles, bx: &LeesEdwardsBox) {
        let n = p.len();
        let rc = self.cutoff(p);
        let l = bx.length;
        let ncell = |len: f64| ((len / rc).floor() as usize).max(1);
        let (nx, ny, nz) = (ncell(l.x), ncell(l.y), ncell(l.z));
        let cell = Vec3::new(l.x / nx as f64, l.y / ny as f64, l.z / nz as f64);
        let idx = |v: f64, c: f64, m: usize| ((v / c).floor() as isize).clamp(0, m as isize - 1) as usize;
        let cell_of: Vec<usize> =
            p.x.iter()
                .map(|x| (idx(x.x, cell.x, nx) * ny + idx(x.y, cell.y, ny)) * nz + idx(x.z, cell.z, nz))
                .collect();
        let ncells = nx * ny * nz;
        let mut start = vec![0usize; ncells + 1];
        for &c in &cell_of {
            start[c + 1] += 1;
        }
        for c in 0..ncells {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            items[fill[c]] = i as u32;
            fill[c] += 1;
        }
        let (skin, range) = (self.skin, self.range);
        let lists: Vec<Vec<u32>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let xi = p.x[i];
                let (ix, iy) = (idx(xi.x, cell.x, nx) as isize, idx(xi.y, cell.y, ny) as isize);
                let mut cand: Vec<u32> = Vec::with_capacity(64);
                for dx in -1isize..=1 {
                    let cx = ix + dx;
                    let zc = if cx < 0 {
                        xi.z + bx.offset
                    } else if cx >= nx as isize {
                        xi.z - bx.offset
                    } else {
                        xi.z
                    };
                    let cx = cx.rem_euclid(nx as isize) as usize;
                    let z_lo = ((zc - rc) / cell.z).floor() as isize;
                    let z_hi = ((zc + rc) / cell.z).floor() as isize;
                    for dy in -1isize..=1 {
                        let cy = (iy + dy).rem_euclid(ny as isize) as usize;
                        for cz in z_lo..=z_hi {
                            let c = (cx * ny + cy) * nz + cz.rem_euclid(nz as isize) as usize;
                            cand.extend(
                                items[start[c]..start[c + 1]]
                                    .iter()
                                    .copied()
                                    .filter(|&j| j as usize > i),
                            );
                        }
                    }
                }
                cand.sort_unstable();
                cand.dedup();
                cand.retain(|&j| {
                    let j = j as usize;
                    let (d, _) = bx.min_image(xi, p.x[j]);
                    let cut = p.radius[i] + p.radius[j] + range + skin;
                    d.norm2() < cut * cut
                });
                cand
            })
            .collect();

        let old_pairs = std::mem::take(&mut self.pairs);
        let mut old_slots = std::mem::take(&mut self.slots).into_iter();
        let total: usize = lists.iter().map(Vec::len).sum();
        let mut pairs = Vec::with_capacity(total);
        let mut slots = Vec::with_capacity(total);
        let mut k = 0usize;
        let mut keep_old_until =
            |pairs: &mut Vec<[u32; 2]>, slots: &mut Vec<Option<Contact>>, key: Option<[u32; 2]>| {
                // Moves old entries with pair < key (all remaining if key is None); returns the slot equal to key.
                while k < old_pairs.len() && key.is_none_or(|q| old_pairs[k] < q) {
                    let s = old_slots.next().flatten();
                    if s.is_some() {
                        pairs.push(old_pairs[k]);
                        slots.push(s);
                    }
                    k += 1;
                }
                if let Some(q) = key
                    && k < old_pairs.len()
                    && old_pairs[k] == q
                {
                    k += 1;
                    return old_slots.next().flatten();
                }
                None
            };
        for (i, js) in lists.iter().enumerate() {
            for &j in js {
                let key = [i as u32, j];
                let s = keep_old_until(&mut pairs, &mut slots, Some(key));
                pairs.push(key);
                slots.push(s);
            }
        }
        keep_old_until(&mut pairs, &mut slots, None);
        self.pairs = pairs;
        self.slots = slots;
        self.disp.clear();
        self.disp.resize(n, Vec3::ZERO);
        self.since_build = 0.0;
        self.builds += 1;
    }

    pub fn active_contacts(&self) -> usize {
        self.slots.iter().filter(|s| s.is_some()).count()
    }
}
