//! The per-pair outcomes of one force evaluation, stored as a byte of kind per pair plus the outcome itself,
//! written and read only for the pairs that are not idle. Most pairs of a Verlet list are idle in a given step
//! (within the skin, not touching), and a full outcome is ~130 bytes, so a scan that reads only the kinds of the
//! idle pairs touches a small fraction of the memory a scan of the outcomes would (the force gather, the tally
//! and the liquid transfers each scan them once per step).
use super::contact::ContactForce;
use super::contacts::Ending;
use super::vec3::Vec3;

/// Outcome of one pair in one step.
#[derive(Debug, Clone, Copy, Default)]
pub enum PairOut {
    #[default]
    Idle,
    Active {
        force: ContactForce,
        branch: Vec3,
        /// Surfaces overlap (counts towards the coordination number).
        touching: bool,
    },
    Ended(Ending),
}

const IDLE: u8 = 0;

/// The outcomes of all pairs of the neighbour list, in pair order.
#[derive(Debug, Clone, Default)]
pub struct PairOuts {
    /// 0 idle, 1 otherwise; an idle pair's entry in `outs` is stale and never read.
    kinds: Vec<u8>,
    outs: Vec<PairOut>,
}

impl PairOuts {
    /// Follows the pair list's length (entries are overwritten by [`Self::slots`] before they are read).
    pub fn resize(&mut self, n: usize) {
        self.kinds.resize(n, IDLE);
        self.outs.resize(n, PairOut::Idle);
    }

    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    /// The outcome of pair `k`.
    #[inline]
    pub fn get(&self, k: usize) -> &PairOut {
        if self.kinds[k] == IDLE {
            &PairOut::Idle
        } else {
            &self.outs[k]
        }
    }

    /// The outcomes in pair order (test reference).
    #[cfg(test)]
    pub fn iter(&self) -> impl Iterator<Item = &PairOut> + '_ {
        (0..self.len()).map(|k| self.get(k))
    }

    /// Replaces `out` with the indices of the pairs that are not idle, ascending ([`push_nonidle`]).
    pub fn nonidle_into(&self, out: &mut Vec<u32>) {
        out.clear();
        push_nonidle(&self.kinds, 0, out);
    }

    /// The kinds and outcomes in consecutive parts of `len` pairs, for evaluating each part on its own thread
    /// (write each pair with [`PairSlot::new`]).
    pub fn parts_mut(&mut self, len: usize) -> impl Iterator<Item = (&mut [u8], &mut [PairOut])> + '_ {
        self.kinds.chunks_mut(len).zip(self.outs.chunks_mut(len))
    }

    /// Mutable per-pair slots for a parallel evaluation: write each pair's outcome with [`PairSlot::set`].
    pub fn slots(&mut self) -> impl rayon::iter::IndexedParallelIterator<Item = PairSlot<'_>> {
        use rayon::prelude::*;
        self.kinds
            .par_iter_mut()
            .zip(self.outs.par_iter_mut())
            .map(|(kind, out)| PairSlot { kind, out })
    }
}

/// Appends to `out` the indices (offset by `base`) of the entries of `kinds` that are not idle, ascending. The
/// kinds are read eight at a time, so the ~90 % of idle pairs of a Verlet list cost a word test each.
pub fn push_nonidle(kinds: &[u8], base: usize, out: &mut Vec<u32>) {
    let words = kinds.chunks_exact(8);
    let tail = words.remainder();
    for (w, word) in words.enumerate() {
        if u64::from_ne_bytes(word.try_into().expect("a chunk of 8 bytes")) != 0 {
            for (b, &kind) in word.iter().enumerate() {
                if kind != IDLE {
                    out.push((base + 8 * w + b) as u32);
                }
            }
        }
    }
    let rest = base + kinds.len() - tail.len();
    for (b, &kind) in tail.iter().enumerate() {
        if kind != IDLE {
            out.push((rest + b) as u32);
        }
    }
}

/// One pair's entry, for writing this step's outcome.
pub struct PairSlot<'a> {
    kind: &'a mut u8,
    out: &'a mut PairOut,
}

impl<'a> PairSlot<'a> {
    pub fn new(kind: &'a mut u8, out: &'a mut PairOut) -> Self {
        Self { kind, out }
    }

    #[inline]
    pub fn set(self, o: PairOut) {
        if let PairOut::Idle = o {
            *self.kind = IDLE;
        } else {
            *self.kind = 1;
            *self.out = o;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn an_idle_pair_reads_idle_whatever_its_stale_entry() {
        let mut outs = PairOuts::default();
        outs.resize(3);
        let ended = PairOut::Ended(Ending {
            t_end: 1.0,
            v_n_sep: 0.5,
            bridge_ruptured: false,
        });
        outs.slots()
            .enumerate()
            .for_each(|(k, s)| s.set(if k == 1 { ended } else { PairOut::Idle }));
        assert!(matches!(outs.get(1), PairOut::Ended(e) if e.t_end == 1.0));
        // The next step finds pair 1 idle: its old outcome stays in memory but is never returned.
        outs.slots().for_each(|s| s.set(PairOut::Idle));
        assert!(outs.iter().all(|o| matches!(o, PairOut::Idle)));
        outs.resize(5);
        assert!(matches!(outs.get(4), PairOut::Idle));
    }

    #[test]
    fn nonidle_indices_are_the_pairs_not_idle_in_order() {
        use crate::dem::vec3::Vec3;
        let mut outs = PairOuts::default();
        // 21 pairs: two full words and a tail of 5, with non-idle pairs at the word edges and in the tail.
        outs.resize(21);
        let hit = [0usize, 7, 8, 15, 16, 20];
        let active = PairOut::Active {
            force: ContactForce::ZERO,
            branch: Vec3::ZERO,
            touching: true,
        };
        outs.slots()
            .enumerate()
            .for_each(|(k, s)| s.set(if hit.contains(&k) { active } else { PairOut::Idle }));
        let mut got = vec![99];
        outs.nonidle_into(&mut got);
        assert_eq!(got, hit.iter().map(|&k| k as u32).collect::<Vec<_>>());
        outs.slots().for_each(|s| s.set(PairOut::Idle));
        outs.nonidle_into(&mut got);
        assert!(got.is_empty());
    }
}
