//! Slab domain decomposition along the body-frame x axis.
//!
//! Rank r owns the particles with `body.x` in `[bounds[r], bounds[r + 1])`; the first slab extends to
//! -inf and the last to +inf, so boundary particles outside the tank always have an owner. Slabs are cut
//! in the body frame because boundary particles are fixed there: only fluid migrates in a plain step, and
//! since the roll is a rigid motion, a body-frame distance equals the world-frame distance the neighbour
//! search uses (as long as `body` is kept equal to `pose.to_body(pos)` for fluid).
//!
//! Call order in a step: `migrate` (after positions changed), then `build_ghosts`, then any number of
//! `update_ghosts_*` on fields laid out like the particles. A step that keeps the particle set of an
//! earlier `build_ghosts` (no migration) calls `refresh_ghosts` instead to bring the same ghosts up to date. `rebalance` is followed by `migrate` and
//! `build_ghosts`. Every method that communicates is collective over the communicator: all ranks must
//! call it, in the same order. The ones that can fail agree on the failure across ranks (or, for the
//! neighbour-only ghost updates, always finish their exchange) so an error never leaves a rank hung.

use super::ghosts::GhostSet;
pub use super::wire::{GhostValue, Xyz};
use crate::particles::Particles;
use mpi::collective::SystemOperation;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Tag};

/// Fine bins of the load-balance histogram over `[x_min, x_max]`.
pub(super) const REBALANCE_BINS: usize = 4096;
/// Tag of the ghost-layer build messages (on the private communicator).
pub(super) const TAG_GHOST_BUILD: Tag = 101;
/// Tag of the ghost-value update messages.
pub(super) const TAG_GHOST_UPDATE: Tag = 102;
/// Tag of the whole-record ghost refresh messages.
pub(super) const TAG_GHOST_REFRESH: Tag = 103;

#[derive(Debug, thiserror::Error)]
pub enum DomainError {
    #[error("rank {rank}: slab {slab} is {slab_width} m wide, thinner than the ghost halo of {halo} m; use fewer ranks or a narrower halo")]
    SlabThinnerThanHalo {
        rank: usize,
        slab: usize,
        slab_width: f64,
        halo: f64,
    },
    #[error("rank {rank}: invalid ghost width {width}")]
    InvalidWidth { rank: usize, width: f64 },
    #[error("rank {rank}: particle id {id} has a non-finite body x = {x}")]
    NonFiniteBody { rank: usize, id: u64, x: f64 },
    #[error(
        "rank {rank}: after migration particle id {id} at body x = {x} belongs to rank {owner}"
    )]
    Misplaced {
        rank: usize,
        id: u64,
        x: f64,
        owner: usize,
    },
    #[error("rank {rank}: migration changed the global particle count from {before} to {after}")]
    CountNotConserved {
        rank: usize,
        before: u64,
        after: u64,
    },
    #[error("rank {rank}: {what}: received {got} values from rank {from}, expected {expected}")]
    MessageSize {
        rank: usize,
        what: &'static str,
        from: usize,
        got: usize,
        expected: usize,
    },
    #[error("rank {rank}: {what}: {records} particle records exceed the MPI count range")]
    MessageTooLarge {
        rank: usize,
        what: &'static str,
        records: usize,
    },
    #[error("rank {rank}: received an invalid particle kind {value} from rank {from}")]
    BadKind {
        rank: usize,
        from: usize,
        value: u64,
    },
    #[error("rank {rank}: ghost update: field has {len} entries and n_owned = {n_owned}, but the ghost set was built for {expected_owned} owned + {expected_ghosts} ghosts (call build_ghosts after migrate)")]
    FieldLayout {
        rank: usize,
        len: usize,
        n_owned: usize,
        expected_owned: usize,
        expected_ghosts: usize,
    },
    #[error("rank {rank}: ghost update before any build_ghosts on the current particle set")]
    NoGhostSet { rank: usize },
    #[error("rank {rank}: ghost refresh: ghost {index} is particle id {held}, but its owner rank {from} sent id {sent} (the ghost set was built for another particle set)")]
    GhostMismatch {
        rank: usize,
        index: usize,
        held: u64,
        sent: u64,
        from: usize,
    },
    #[error("rank {rank}: invalid slab bounds: {reason}")]
    InvalidBounds { rank: usize, reason: String },
    #[error("rank {rank}: {what} failed on rank {failed} (see its message)")]
    Remote {
        rank: usize,
        failed: usize,
        what: &'static str,
    },
}

pub struct Domain {
    /// The caller's communicator, for the collectives and for `comm()`.
    pub(super) comm: SimpleCommunicator,
    /// A private duplicate for point-to-point traffic, so our messages never match anyone else's.
    pub(super) p2p: SimpleCommunicator,
    pub(super) rank: usize,
    pub(super) size: usize,
    pub(super) x_min: f64,
    pub(super) x_max: f64,
    pub(super) bounds: Vec<f64>,
    pub(super) ghosts: Option<GhostSet>,
    /// Particles that changed rank in the last `migrate`, all ranks.
    pub(super) migrated: u64,
}

impl Domain {
    /// Equal-width slabs over `[x_min, x_max]`. Collective (duplicates the communicator).
    pub fn new(comm: SimpleCommunicator, x_min: f64, x_max: f64) -> Domain {
        let rank = comm.rank() as usize;
        let size = comm.size() as usize;
        let p2p = comm.duplicate();
        let bounds = (0..=size)
            .map(|k| x_min + (x_max - x_min) * k as f64 / size as f64)
            .collect();
        Domain {
            comm,
            p2p,
            rank,
            size,
            x_min,
            x_max,
            bounds,
            ghosts: None,
            migrated: 0,
        }
    }

    /// Particles that changed rank in the last `migrate`, summed over ranks.
    pub fn last_migrated(&self) -> u64 {
        self.migrated
    }

    pub fn rank(&self) -> usize {
        self.rank
    }

    pub fn size(&self) -> usize {
        self.size
    }

    pub fn comm(&self) -> &SimpleCommunicator {
        &self.comm
    }

    /// `size + 1` cut points; the outer two are nominal (the end slabs are unbounded).
    pub fn bounds(&self) -> &[f64] {
        &self.bounds
    }

    /// Replaces the slab bounds (same values on every rank). The caller then calls `migrate`.
    pub fn set_bounds(&mut self, bounds: &[f64]) -> Result<(), DomainError> {
        let bad = |reason: String| DomainError::InvalidBounds {
            rank: self.rank,
            reason,
        };
        if bounds.len() != self.size + 1 {
            return Err(bad(format!(
                "{} values for {} ranks (need size + 1)",
                bounds.len(),
                self.size
            )));
        }
        if bounds.iter().any(|b| !b.is_finite()) || bounds.windows(2).any(|w| w[1] < w[0]) {
            return Err(bad(format!("not finite and non-decreasing: {bounds:?}")));
        }
        self.bounds = bounds.to_vec();
        self.ghosts = None;
        Ok(())
    }

    /// The rank whose slab holds `body_x`. Interior cuts belong to the slab above them.
    pub fn owner_of(&self, body_x: f64) -> usize {
        self.bounds[1..self.size].partition_point(|&b| b <= body_x)
    }

    /// New bounds with about equal weight per rank; `weight[i]` is the weight of owned particle i
    /// (e.g. 1 for a PPE unknown). Cuts fall on the edges of a global histogram of body x over
    /// `REBALANCE_BINS` bins of `[x_min, x_max]` (particles outside fall in the end bins, which the
    /// unbounded end slabs hold anyway). Returns the imbalance before. The caller must then `migrate`
    /// (and `build_ghosts`). Collective.
    ///
    /// # Panics
    /// If `weight` is shorter than `p.n_owned`.
    pub fn rebalance(&mut self, p: &Particles, weight: &[f64]) -> f64 {
        self.rebalance_min_width(p, weight, 0.0)
    }

    /// `rebalance`, keeping every interior slab at least `min_width` wide (the ghost halo, which
    /// `build_ghosts` requires): cuts that would come closer are pushed up in turn. Collective.
    ///
    /// # Panics
    /// If `weight` is shorter than `p.n_owned`.
    pub fn rebalance_min_width(&mut self, p: &Particles, weight: &[f64], min_width: f64) -> f64 {
        assert!(
            weight.len() >= p.n_owned,
            "rank {}: rebalance got {} weights for {} owned particles",
            self.rank,
            weight.len(),
            p.n_owned
        );
        let w = &weight[..p.n_owned];
        let before = self.imbalance(w.iter().sum());
        self.ghosts = None;
        if self.size == 1
            || self.x_max.partial_cmp(&self.x_min) != Some(std::cmp::Ordering::Greater)
        {
            return before;
        }
        let nb = REBALANCE_BINS;
        let dx = (self.x_max - self.x_min) / nb as f64;
        let mut local = vec![0.0f64; nb];
        for (b, &wi) in p.body[..p.n_owned].iter().zip(w) {
            let k = ((b.x - self.x_min) / dx).floor();
            // NaN lands in bin 0; migrate reports it.
            let k = if k.is_nan() {
                0
            } else {
                k.clamp(0.0, (nb - 1) as f64) as usize
            };
            local[k] += wi;
        }
        let mut hist = vec![0.0f64; nb];
        self.comm
            .all_reduce_into(&local[..], &mut hist[..], SystemOperation::sum());
        // cum[j] = weight of bins below edge j.
        let mut cum = Vec::with_capacity(nb + 1);
        cum.push(0.0);
        for h in &hist {
            cum.push(cum[cum.len() - 1] + h);
        }
        let total = cum[nb];
        if total <= 0.0 {
            return before;
        }
        let mut bounds = self.bounds.clone();
        let mut j = 0usize;
        for (k, cut) in bounds.iter_mut().enumerate().take(self.size).skip(1) {
            let target = total * k as f64 / self.size as f64;
            // Smallest edge reaching the target, or the one before if that is closer; monotone in k.
            while j < nb && cum[j] < target {
                j += 1;
            }
            let e = if j > 0 && (target - cum[j - 1]) < (cum[j] - target) {
                j - 1
            } else {
                j
            };
            *cut = self.x_min + e as f64 * dx;
        }
        bounds[0] = self.x_min;
        bounds[self.size] = self.x_max;
        // Keep them non-decreasing even with the edge choice above, and interior slabs (1..size-1)
        // at least min_width wide.
        for k in 1..=self.size {
            let interior = k >= 2 && k < self.size;
            let floor = if interior {
                bounds[k - 1] + min_width.max(0.0)
            } else {
                bounds[k - 1]
            };
            if bounds[k] < floor {
                bounds[k] = floor;
            }
        }
        self.bounds = bounds;
        before
    }

    /// Sends to and receives from the two neighbours without deadlock (non-blocking sends, blocking
    /// matched receives). Missing neighbours give empty vectors.
    pub(super) fn exchange<T: Equivalence + Copy + Default>(
        &self,
        mut to_left: Vec<T>,
        mut to_right: Vec<T>,
        tag: Tag,
    ) -> (Vec<T>, Vec<T>) {
        let left = (self.rank > 0).then(|| self.rank as i32 - 1);
        let right = (self.rank + 1 < self.size).then(|| self.rank as i32 + 1);
        // Every message carries one trailing pad value, so no buffer is ever empty (an empty Vec's
        // dangling pointer may be 0x1, which Open MPI reads as MPI_IN_PLACE).
        to_left.push(T::default());
        to_right.push(T::default());
        let unpad = |mut v: Vec<T>| {
            v.pop();
            v
        };
        let (from_left, from_right) = mpi::request::scope(|scope| {
            let sl = left.map(|l| {
                self.p2p
                    .process_at_rank(l)
                    .immediate_send_with_tag(scope, &to_left[..], tag)
            });
            let sr = right.map(|r| {
                self.p2p
                    .process_at_rank(r)
                    .immediate_send_with_tag(scope, &to_right[..], tag)
            });
            let from_left = left.map_or_else(Vec::new, |l| {
                self.p2p.process_at_rank(l).receive_vec_with_tag::<T>(tag).0
            });
            let from_right = right.map_or_else(Vec::new, |r| {
                self.p2p.process_at_rank(r).receive_vec_with_tag::<T>(tag).0
            });
            if let Some(s) = sl {
                s.wait();
            }
            if let Some(s) = sr {
                s.wait();
            }
            (from_left, from_right)
        });
        (unpad(from_left), unpad(from_right))
    }
}

pub(super) fn displacements(counts: &[Count]) -> Vec<Count> {
    let mut d = Vec::with_capacity(counts.len());
    let mut acc: Count = 0;
    for &c in counts {
        d.push(acc);
        acc += c;
    }
    d
}
