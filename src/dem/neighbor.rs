//! Verlet neighbour list built from a cell list, correct for polydisperse radii and Lees–Edwards images.
//!
//! Cells have edge ≥ r_c = d_max + range + skin (the largest possible pair cutoff), so all partners of a particle
//! lie in the 3 × 3 layers around its cell; across the shear planes the search window along z is centred on the
//! image-shifted coordinate z ± s. A pair (i < j) is listed when its minimum-image distance is below
//! r_i + r_j + range + skin. The list is rebuilt when 2 max|Δ_pec| + |γ| r_c T > skin, where Δ_pec is each
//! particle's displacement relative to the imposed flow since the last build and T the time since then (the affine
//! term bounds the relative drift of a pair under shear). Contact state lives in `slots`, parallel to `pairs`, and
//! is carried over by a merge of the two sorted lists; live contacts are always kept.
//!
//! With at least 3 cells per axis the cutoff is below L/3, so a pair within it has one image only, the one of the
//! visited cell: its separation is then computed with that cell's periodic shift and the same floating-point
//! operations as [`LeesEdwardsBox::min_image`], without the image tests (test
//! `cell_list_build_equals_the_brute_force_pair_list`).
use rayon::prelude::*;

use crate::core::team::Team;

use super::boundary::LeesEdwardsBox;
use super::contacts::Contact;
use super::particles::Particles;
use super::vec3::Vec3;

/// Particles per work item of the parallel build (fixed, so the work split does not depend on the thread count).
const BUILD_BLOCK: usize = 128;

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
    ///
    /// Particles are binned by a counting sort whose cell-ordered copies of positions and radii make the candidate
    /// scan contiguous; each particle's partners j > i are tested for distance as they are scanned, so only the few
    /// listed ones are sorted. Particles are processed in fixed blocks of `BUILD_BLOCK` whose lists are joined in
    /// order, so the list is the same for any thread count.
    pub fn build(&mut self, p: &Particles, bx: &LeesEdwardsBox) {
        self.build_on(p, bx, None);
    }

    /// [`Self::build`] with the blocks scanned by `team` (contiguous runs of blocks per thread) instead of rayon;
    /// the list is the same.
    pub fn build_on(&mut self, p: &Particles, bx: &LeesEdwardsBox, team: Option<&Team>) {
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
        // Cell-ordered copies: the scan below reads them contiguously.
        let xs: Vec<Vec3> = items.iter().map(|&i| p.x[i as usize]).collect();
        let rs: Vec<f64> = items.iter().map(|&i| p.radius[i as usize]).collect();
        let z_cells = |zc: f64| {
            let lo = ((zc - rc) / cell.z).floor() as isize;
            let hi = ((zc + rc) / cell.z).floor() as isize;
            (lo, hi)
        };
        let (skin, range) = (self.skin, self.range);
        // With ≥ 3 cells per axis the cutoff is below L/3, so a pair within it has exactly one image, the one of
        // the visited cell; smaller boxes fall back to the general minimum image.
        let known_image = nx >= 3 && ny >= 3 && nz >= 3;
        let scan = |b: usize| {
            let (lo, hi) = (b * BUILD_BLOCK, ((b + 1) * BUILD_BLOCK).min(n));
            let mut counts = Vec::with_capacity(hi - lo);
            let mut js: Vec<u32> = Vec::with_capacity(8 * (hi - lo));
            for i in lo..hi {
                let first = js.len();
                let (xi, ri) = (p.x[i], p.radius[i]);
                let (ix, iy) = (idx(xi.x, cell.x, nx) as isize, idx(xi.y, cell.y, ny) as isize);
                for dx in -1isize..=1 {
                    let cx = ix + dx;
                    let zc = if cx < 0 {
                        xi.z + bx.offset
                    } else if cx >= nx as isize {
                        xi.z - bx.offset
                    } else {
                        xi.z
                    };
                    // Image of the cell row: x shifted by sx·L_x carries the Lees–Edwards offset along z.
                    let sx = cx.div_euclid(nx as isize) as f64;
                    let cx = cx.rem_euclid(nx as isize) as usize;
                    let (z_lo, z_hi) = z_cells(zc);
                    for dy in -1isize..=1 {
                        let sy = (iy + dy).div_euclid(ny as isize) as f64;
                        let cy = (iy + dy).rem_euclid(ny as isize) as usize;
                        for cz in z_lo..=z_hi {
                            let sz = cz.div_euclid(nz as isize) as f64;
                            let c = (cx * ny + cy) * nz + cz.rem_euclid(nz as isize) as usize;
                            for k in start[c]..start[c + 1] {
                                let j = items[k];
                                if j as usize <= i {
                                    continue;
                                }
                                let d = if known_image {
                                    // The same operations as `min_image` for this image, without its tests.
                                    let mut d = xi - xs[k];
                                    if sx != 0.0 {
                                        d.x -= sx * l.x;
                                        d.z -= sx * bx.offset;
                                    }
                                    if sy != 0.0 {
                                        d.y -= l.y * sy;
                                    }
                                    if sz != 0.0 {
                                        d.z -= l.z * sz;
                                    }
                                    d
                                } else {
                                    bx.min_image(xi, xs[k]).0
                                };
                                let cut = ri + rs[k] + range + skin;
                                if d.norm2() < cut * cut {
                                    js.push(j);
                                }
                            }
                        }
                    }
                }
                js[first..].sort_unstable();
                // A window wider than the box visits a cell twice: drop repeats from the sorted tail.
                let mut w = first;
                for r in first..js.len() {
                    if w == first || js[r] != js[w - 1] {
                        js[w] = js[r];
                        w += 1;
                    }
                }
                js.truncate(w);
                counts.push((js.len() - first) as u32);
            }
            (counts, js)
        };
        let nblocks = n.div_ceil(BUILD_BLOCK);
        let blocks: Vec<(Vec<u32>, Vec<u32>)> = match team {
            Some(team) => team.map(nblocks, scan),
            None => (0..nblocks).into_par_iter().map(scan).collect(),
        };

        let old_pairs = std::mem::take(&mut self.pairs);
        let mut old_slots = std::mem::take(&mut self.slots).into_iter();
        let total: usize = blocks.iter().map(|(_, js)| js.len()).sum();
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
        for (b, (counts, js)) in blocks.iter().enumerate() {
            let mut js = js.iter();
            for (i, &count) in (b * BUILD_BLOCK..).zip(counts) {
                for &j in js.by_ref().take(count as usize) {
                    let key = [i as u32, j];
                    let s = keep_old_until(&mut pairs, &mut slots, Some(key));
                    pairs.push(key);
                    slots.push(s);
                }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::rng::Rng;

    /// Polydisperse spheres (radius 0.3–0.6 mm) placed at random in the box (overlaps allowed: the list is geometric).
    fn random_particles(n: usize, l: Vec3, seed: u64) -> Particles {
        let mut rng = Rng::seed(seed);
        let mut p = Particles::default();
        for k in 0..n {
            p.id.push(k as u64);
            p.radius.push(rng.range(0.3e-3, 0.6e-3));
            p.x.push(Vec3::new(rng.range(0.0, l.x), rng.range(0.0, l.y), rng.range(0.0, l.z)));
        }
        p
    }

    /// All pairs i < j whose minimum-image distance is below r_i + r_j + range + skin, by brute force.
    fn brute_force(p: &Particles, bx: &LeesEdwardsBox, skin: f64, range: f64) -> Vec<[u32; 2]> {
        let mut out = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let (d, _) = bx.min_image(p.x[i], p.x[j]);
                let cut = p.radius[i] + p.radius[j] + range + skin;
                if d.norm2() < cut * cut {
                    out.push([i as u32, j as u32]);
                }
            }
        }
        out
    }

    /// The cell-list build lists exactly the brute-force pairs, in order, for boxes with ≥ 3 cells per axis (the
    /// known-image path) and with fewer (the general minimum image), at Lees–Edwards offsets that shift the z window
    /// across cell boundaries, on 1 and 2 threads.
    #[test]
    fn cell_list_build_equals_the_brute_force_pair_list() {
        let (skin, range) = (0.2e-3, 0.05e-3);
        for (k, l) in [
            Vec3::new(8e-3, 6e-3, 9e-3),
            Vec3::new(3e-3, 2.5e-3, 8e-3),
            Vec3::new(12e-3, 5e-3, 2.2e-3),
        ]
        .into_iter()
        .enumerate()
        {
            let p = random_particles(400, l, 11 + k as u64);
            for offset in [0.0, 0.37 * l.z, 0.91 * l.z] {
                let mut bx = LeesEdwardsBox::new(l, 50.0);
                bx.offset = offset;
                let want = brute_force(&p, &bx, skin, range);
                assert!(want.len() > 100, "the case has pairs to find ({})", want.len());
                for threads in [1, 2] {
                    let mut nl = NeighborList::new(skin, range, p.len());
                    crate::core::par::pool(threads).install(|| nl.build(&p, &bx));
                    assert_eq!(nl.pairs, want, "box {l:?}, offset {offset}, {threads} thread(s)");
                    assert_eq!(nl.slots.len(), nl.pairs.len());
                }
            }
        }
    }
}
