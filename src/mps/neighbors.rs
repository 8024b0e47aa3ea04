//! Cell-linked-list neighbour search, O(N).
//!
//! Lists are built with radius `re_max + skin`; operators test the distance again at the positions they
//! are evaluated at, so the same lists serve the viscous term at r^n and the PPE at r* as long as no
//! particle moved more than skin/2 in between (checked by the step).
//!
//! Each list is put in the order of its neighbours' global ids ([`NeighborList::build_in_key_order`]), so every
//! sum over neighbours adds its terms in an order that does not depend on where the particles were when
//! the list was built, nor on their storage order: a list kept over several steps and one built afresh
//! give the same round-off.

use crate::base::geometry::Vec3;
use crate::mps::cells::{Cells, KeyOrder};
use crate::mps::operators::NearPairs;

/// Compressed neighbour lists: the neighbours of particle i are `idx[start[i]..start[i+1]]`.
#[derive(Debug, Default, Clone)]
pub struct NeighborList {
    pub start: Vec<u32>,
    pub idx: Vec<u32>,
    /// Radius the lists were built with, m.
    pub radius: f64,
    // Scratch buffers, kept to avoid allocation per step.
    cell_of: Vec<u32>,
    all: Cells,
    narrow: Cells,
    by_key: Vec<u32>,
    rank: Vec<u32>,
    slot: Vec<u32>,
}

/// `by_key`: the indices 0..key.len() in increasing key (distinct keys). Global ids are dense, so
/// they are placed by direct addressing when their span is a few times their number; otherwise (or on a
/// repeated key) sorted.
fn order_by_key(key: &[u64], by_key: &mut Vec<u32>, slot: &mut Vec<u32>) {
    let n = key.len();
    by_key.clear();
    let (lo, hi) = key
        .iter()
        .fold((u64::MAX, 0), |(lo, hi), &k| (lo.min(k), hi.max(k)));
    if n > 0 && hi - lo < 4 * n as u64 + 64 {
        slot.clear();
        slot.resize((hi - lo) as usize + 1, u32::MAX);
        let mut distinct = true;
        for (j, &k) in key.iter().enumerate() {
            let s = &mut slot[(k - lo) as usize];
            distinct &= *s == u32::MAX;
            *s = j as u32;
        }
        if distinct {
            by_key.extend(slot.iter().copied().filter(|&j| j != u32::MAX));
            return;
        }
    }
    by_key.extend(0..n as u32);
    by_key.sort_unstable_by_key(|&j| key[j as usize]);
}

/// Sorts a list of ranks: a long one (3D, with the Verlet skin: some 400) by radix, which has no
/// comparison to mispredict (0.85x the build at 4 mm, docs/performance.md); a short one
/// (2D: some 66) by comparison, which is as fast there.
fn sort_ranks(list: &mut [u32]) {
    const RADIX_FROM: usize = 96;
    if list.len() >= RADIX_FROM {
        radsort::sort(list);
    } else {
        list.sort_unstable();
    }
}

impl NeighborList {
    /// Builds lists for the particles with `owner(i)` true, over candidates with `candidate(i)` true,
    /// within `radius`. `pos` holds every local particle (owned and ghosts). A list holds its neighbours
    /// in the order of the cell scan.
    pub fn build(
        &mut self,
        pos: &[Vec3],
        candidate: impl Fn(usize) -> bool,
        owner: impl Fn(usize) -> bool,
        radius: f64,
        dim: usize,
    ) {
        self.build_ordered(
            pos,
            candidate,
            owner,
            |_| false,
            |_| false,
            radius,
            dim,
            None,
        );
    }

    /// [`NeighborList::build`], each list in increasing `key` of its neighbours (`key[j]`: one distinct
    /// value per local particle, the global ids).
    ///
    /// # Panics
    /// If `key` is shorter than `pos`.
    pub fn build_in_key_order(
        &mut self,
        pos: &[Vec3],
        candidate: impl Fn(usize) -> bool,
        owner: impl Fn(usize) -> bool,
        radius: f64,
        dim: usize,
        key: &[u64],
    ) {
        self.build_ordered(
            pos,
            candidate,
            owner,
            |_| false,
            |_| false,
            radius,
            dim,
            Some(key),
        );
    }

    /// [`NeighborList::build_in_key_order`], except that the owners with `narrow_owner(i)` get only
    /// the candidates with `narrow_candidate(j)` too: each such list is the subsequence of those
    /// candidates of the list it would have had, in the same order.
    #[allow(clippy::too_many_arguments)]
    pub fn build_in_key_order_narrowed(
        &mut self,
        pos: &[Vec3],
        candidate: impl Fn(usize) -> bool,
        owner: impl Fn(usize) -> bool,
        narrow_owner: impl Fn(usize) -> bool,
        narrow_candidate: impl Fn(usize) -> bool,
        radius: f64,
        dim: usize,
        key: &[u64],
    ) {
        self.build_ordered(
            pos,
            candidate,
            owner,
            narrow_owner,
            narrow_candidate,
            radius,
            dim,
            Some(key),
        );
    }

    #[allow(clippy::too_many_arguments)]
    fn build_ordered(
        &mut self,
        pos: &[Vec3],
        candidate: impl Fn(usize) -> bool,
        owner: impl Fn(usize) -> bool,
        narrow_owner: impl Fn(usize) -> bool,
        narrow_candidate: impl Fn(usize) -> bool,
        radius: f64,
        dim: usize,
        key: Option<&[u64]>,
    ) {
        self.radius = radius;
        let n = pos.len();
        // Cells of half the radius, scanned two deep: 5^D half-cells cover 1.7x (3D) less volume than
        // 3^D whole ones, so fewer distance tests per particle.
        const SPLIT: usize = 2;
        let cell = radius / SPLIT as f64;
        // With a key, a list is filled with its neighbours' ranks in key order (u32, cheaper to sort than
        // the keys), sorted while it is still in cache, and mapped back to indices.
        let (mut by_key, mut rank) = (
            std::mem::take(&mut self.by_key),
            std::mem::take(&mut self.rank),
        );
        by_key.clear();
        rank.clear();
        if let Some(key) = key {
            order_by_key(&key[..n], &mut by_key, &mut self.slot);
            rank.resize(n, 0);
            for (r, &j) in by_key.iter().enumerate() {
                rank[j as usize] = r as u32;
            }
        }
        let ordered = key.is_some();
        let key_order = ordered.then_some(KeyOrder {
            by_key: &by_key,
            rank: &rank,
        });
        let (mut all, mut narrow) = (
            std::mem::take(&mut self.all),
            std::mem::take(&mut self.narrow),
        );
        all.bin(pos, &candidate, cell, dim, &mut self.cell_of, key_order);
        let any_narrow = (0..n).any(|i| owner(i) && narrow_owner(i));
        if any_narrow {
            narrow.bin(
                pos,
                |i| candidate(i) && narrow_candidate(i),
                cell,
                dim,
                &mut self.cell_of,
                key_order,
            );
        }
        let r2 = radius * radius;
        let r2_cull = r2 * (1.0 + 1e-9);
        self.start.clear();
        self.start.reserve(n + 1);
        self.start.push(0);
        self.idx.clear();
        let reach = SPLIT as isize;
        let (zr, yr) = (if dim == 3 { reach } else { 0 }, reach);
        for (i, &pi) in pos.iter().enumerate() {
            if owner(i) {
                let first = self.idx.len();
                let cells = if any_narrow && narrow_owner(i) {
                    &narrow
                } else {
                    &all
                };
                let Some(grid) = &cells.grid else {
                    self.start.push(self.idx.len() as u32);
                    continue;
                };
                let c = grid.coords(&pi);
                for dz in -zr..=zr {
                    let z = c[2] as isize + dz;
                    if z < 0 || z >= grid.dims[2] as isize {
                        continue;
                    }
                    let gz2 = grid.gap2(&pi, 2, z as usize);
                    for dy in -yr..=yr {
                        let y = c[1] as isize + dy;
                        if y < 0 || y >= grid.dims[1] as isize {
                            continue;
                        }
                        // Only the cells of the row that the sphere reaches: rows beyond the radius
                        // are skipped and the rest trimmed in x, which leaves out cells with no
                        // point within the radius (a margin covers the binning's round-off).
                        let gyz2 = gz2 + grid.gap2(&pi, 1, y as usize);
                        if gyz2 >= r2_cull {
                            continue;
                        }
                        let ext = (r2_cull - gyz2).sqrt();
                        let x0 = (c[0] as isize - reach).max(0) as usize;
                        let x1 = (c[0] + SPLIT).min(grid.dims[0] - 1);
                        let (x0, x1) = (
                            x0.max(grid.cell_at(pi.x - ext, 0)),
                            x1.min(grid.cell_at(pi.x + ext, 0)),
                        );
                        if x0 > x1 {
                            continue;
                        }
                        let row = grid.index([0, y as usize, z as usize]);
                        let (s, e) = (
                            cells.cell_start[row + x0] as usize,
                            cells.cell_start[row + x1 + 1] as usize,
                        );
                        // Every candidate is written and the hits advance the cursor: no branch to
                        // mispredict.
                        let mut m = self.idx.len();
                        self.idx.resize(m + (e - s), 0);
                        let out = &mut self.idx[..];
                        let hits = cells.sorted[s..e]
                            .iter()
                            .zip(&cells.at[s..e])
                            .zip(&cells.tag[s..e]);
                        for ((&j, pj), &tag) in hits {
                            out[m] = tag;
                            m += usize::from((j as usize != i) & ((pj - pi).norm_squared() < r2));
                        }
                        self.idx.truncate(m);
                    }
                }
                if ordered {
                    let list = &mut self.idx[first..];
                    sort_ranks(list);
                    for j in list.iter_mut() {
                        *j = by_key[*j as usize];
                    }
                }
            }
            self.start.push(self.idx.len() as u32);
        }
        (self.by_key, self.rank) = (by_key, rank);
        (self.all, self.narrow) = (all, narrow);
    }

    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.idx[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Number of stored pairs.
    pub fn pairs(&self) -> usize {
        self.idx.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell search must find exactly the pairs a brute-force search finds.
    #[test]
    fn matches_brute_force() {
        let mut pos = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            pos.push(Vec3::new(rnd(), rnd() * 0.5, rnd() * 0.2));
        }
        for dim in [2, 3] {
            let pts: Vec<Vec3> = pos
                .iter()
                .map(|p| {
                    if dim == 2 {
                        Vec3::new(p.x, p.y, 0.0)
                    } else {
                        *p
                    }
                })
                .collect();
            let mut nl = NeighborList::default();
            let r = 0.03;
            nl.build(&pts, |i| i % 7 != 0, |i| i % 3 != 0, r, dim);
            for i in 0..pts.len() {
                let mut got: Vec<u32> = nl.of(i).to_vec();
                got.sort();
                let want: Vec<u32> = if i % 3 != 0 {
                    (0..pts.len())
                        .filter(|&j| j != i && j % 7 != 0 && (pts[j] - pts[i]).norm() < r)
                        .map(|j| j as u32)
                        .collect()
                } else {
                    vec![]
                };
                assert_eq!(got, want, "particle {i}, dim {dim}");
            }
        }
    }

    /// Owners beyond the candidates' bounding box (first-layer walls against a fluid grid) and
    /// pairs at the radius within round-off: the culled scan finds what a brute-force search finds.
    #[test]
    fn owners_outside_the_grid_match_brute_force() {
        let l0 = 0.004;
        let r = 3.3 * l0;
        let mut pos: Vec<Vec3> = Vec::new();
        for x in 0..30 {
            for y in 0..12 {
                for z in 0..8 {
                    pos.push(Vec3::new(x as f64 * l0, y as f64 * l0, z as f64 * l0));
                }
            }
        }
        let n_cand = pos.len();
        // Owners below, beside and beyond the block, some exactly r from a lattice point.
        for k in 0..40 {
            let t = k as f64 * 0.37 * l0;
            pos.push(Vec3::new(t, -0.5 * l0 - 0.02 * t, 3.0 * l0));
            pos.push(Vec3::new(-r + 1e-3 * t, 5.0 * l0, 2.0 * l0));
            pos.push(Vec3::new(
                29.0 * l0 + 0.5 * t,
                11.0 * l0 + 0.2 * t,
                7.0 * l0 + 0.1 * t,
            ));
        }
        pos.push(Vec3::new(-r, 4.0 * l0, 4.0 * l0));
        let mut nl = NeighborList::default();
        nl.build(&pos, |j| j < n_cand, |i| i >= n_cand || i % 11 == 0, r, 3);
        for i in 0..pos.len() {
            let mut got: Vec<u32> = nl.of(i).to_vec();
            got.sort();
            let want: Vec<u32> = if i >= n_cand || i % 11 == 0 {
                (0..n_cand)
                    .filter(|&j| j != i && (pos[j] - pos[i]).norm_squared() < r * r)
                    .map(|j| j as u32)
                    .collect()
            } else {
                vec![]
            };
            assert_eq!(got, want, "particle {i}");
        }
    }

    /// With `build_in_key_order` every list holds the same neighbours in increasing key, whatever the storage
    /// order: the same points stored in reverse give the same key sequence per particle.
    #[test]
    fn lists_follow_the_key_order() {
        let l0 = 0.01;
        let pos: Vec<Vec3> = (0..400)
            .map(|k| Vec3::new((k % 20) as f64 * l0, (k / 20) as f64 * l0, 0.0))
            .collect();
        // Distinct keys in an order unrelated to the lattice.
        let key: Vec<u64> = (0..pos.len() as u64).map(|k| (k * 7919) % 4001).collect();
        let rev_pos: Vec<Vec3> = pos.iter().rev().copied().collect();
        let rev_key: Vec<u64> = key.iter().rev().copied().collect();
        let (mut a, mut b) = (NeighborList::default(), NeighborList::default());
        a.build_in_key_order(&pos, |_| true, |_| true, 3.1 * l0, 2, &key);
        b.build_in_key_order(&rev_pos, |_| true, |_| true, 3.1 * l0, 2, &rev_key);
        for i in 0..pos.len() {
            let ka: Vec<u64> = a.of(i).iter().map(|&j| key[j as usize]).collect();
            let kb: Vec<u64> = b
                .of(pos.len() - 1 - i)
                .iter()
                .map(|&j| rev_key[j as usize])
                .collect();
            assert!(ka.windows(2).all(|w| w[0] < w[1]), "particle {i}: {ka:?}");
            assert_eq!(ka, kb, "particle {i}");
        }
    }
    /// The key order by direct addressing (dense keys) is the order of a sort, and a repeated key falls
    /// back to the sort.
    #[test]
    fn key_order_matches_a_sort() {
        let (mut got, mut slot) = (Vec::new(), Vec::new());
        let dense: Vec<u64> = (0..500u64).map(|k| 1000 + (k * 7919) % 1500).collect();
        let sparse: Vec<u64> = (0..500u64).map(|k| (k * 7919) % 4001 * 1_000_003).collect();
        let repeated: Vec<u64> = (0..500u64).map(|k| 1000 + k / 2).collect();
        for key in [dense, sparse, repeated, vec![], vec![5]] {
            order_by_key(&key, &mut got, &mut slot);
            let mut want: Vec<u32> = (0..key.len() as u32).collect();
            want.sort_by_key(|&j| (key[j as usize], j));
            let keys = |v: &[u32]| v.iter().map(|&j| key[j as usize]).collect::<Vec<_>>();
            assert_eq!(keys(&got), keys(&want));
            let mut seen = got.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..key.len() as u32).collect::<Vec<_>>());
        }
    }

    /// A narrowed owner's list is its full list with the other candidates taken out, in the same
    /// order, and every other owner's list is unchanged: the sums over the kept candidates are the
    /// same to the bit.
    #[test]
    fn narrowed_lists_are_subsequences() {
        let mut s = 777u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let pos: Vec<Vec3> = (0..1500)
            .map(|_| Vec3::new(rnd() * 0.3, rnd() * 0.2, rnd() * 0.1))
            .collect();
        let key: Vec<u64> = (0..pos.len() as u64).map(|k| (k * 7919) % 4001).collect();
        let (narrow_owner, narrow_cand) = (|i: usize| i % 4 == 1, |j: usize| j.is_multiple_of(3));
        let (mut full, mut cut) = (NeighborList::default(), NeighborList::default());
        let r = 0.03;
        full.build_in_key_order(&pos, |i| i % 5 != 0, |i| i % 2 == 1, r, 3, &key);
        cut.build_in_key_order_narrowed(
            &pos,
            |i| i % 5 != 0,
            |i| i % 2 == 1,
            narrow_owner,
            narrow_cand,
            r,
            3,
            &key,
        );
        let mut narrowed = 0;
        for i in 0..pos.len() {
            let want: Vec<u32> = if narrow_owner(i) {
                narrowed += 1;
                full.of(i)
                    .iter()
                    .copied()
                    .filter(|&j| narrow_cand(j as usize))
                    .collect()
            } else {
                full.of(i).to_vec()
            };
            assert_eq!(cut.of(i), &want[..], "particle {i}");
        }
        assert!(narrowed > 0 && cut.pairs() < full.pairs());
    }
}

/// The part of a [`NeighborList`] within a smaller radius, with a weight per pair computed once: the
/// number density, free surface, divergence and gradient share the number-density support, which in 3D
/// with 2.1/3.1 l0 holds a quarter of the Laplacian's pairs.
#[derive(Debug, Default, Clone)]
pub struct WeightedList {
    pub start: Vec<u32>,
    pub idx: Vec<u32>,
    pub w: Vec<f64>,
    pairs: NearPairs,
}

impl WeightedList {
    /// Keeps the pairs of `list` with a positive `weight(r)`, evaluated at `pos`; `weight` is 0 from
    /// `support` on (the pairs clearly beyond it are not evaluated).
    pub fn filter(
        &mut self,
        list: &NeighborList,
        pos: &[Vec3],
        support: f64,
        weight: impl Fn(f64) -> f64,
    ) {
        let n = list.start.len().saturating_sub(1);
        self.clear();
        for i in 0..n {
            self.pairs
                .gather_with(pos, &pos[i], list.of(i), support, &weight);
            let pairs = std::mem::take(&mut self.pairs);
            self.push_list(&pairs);
            self.pairs = pairs;
        }
    }

    /// Empties the lists; [`WeightedList::push_list`] appends them, particle 0 first.
    pub fn clear(&mut self) {
        self.start.clear();
        self.start.push(0);
        self.idx.clear();
        self.w.clear();
    }

    /// Appends the list of the next particle: the pairs of `pairs` with a positive weight.
    pub fn push_list(&mut self, pairs: &NearPairs) {
        // The gather keeps a round-off sliver beyond the radius, so nearly always every pair has
        // W > 0 and the list is copied whole.
        if pairs.w().iter().all(|&w| w > 0.0) {
            self.idx.extend_from_slice(pairs.j());
            self.w.extend_from_slice(pairs.w());
        } else {
            let kept = || pairs.j().iter().zip(pairs.w()).filter(|&(_, &w)| w > 0.0);
            self.idx.extend(kept().map(|(&j, _)| j));
            self.w.extend(kept().map(|(_, &w)| w));
        }
        self.start.push(self.idx.len() as u32);
    }

    /// Appends an empty list for the next particle.
    pub fn push_empty(&mut self) {
        self.start.push(self.idx.len() as u32);
    }

    /// Neighbours of i and their weights.
    #[inline]
    pub fn of(&self, i: usize) -> (&[u32], &[f64]) {
        let (s, e) = (self.start[i] as usize, self.start[i + 1] as usize);
        (&self.idx[s..e], &self.w[s..e])
    }
}
