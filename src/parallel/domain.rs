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

use crate::base::geometry::Vec3;
use crate::particles::{Kind, Particles};
use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Tag};

/// Fine bins of the load-balance histogram over `[x_min, x_max]`.
const REBALANCE_BINS: usize = 4096;
/// Tag of the ghost-layer build messages (on the private communicator).
const TAG_GHOST_BUILD: Tag = 101;
/// Tag of the ghost-value update messages.
const TAG_GHOST_UPDATE: Tag = 102;
/// Tag of the whole-record ghost refresh messages.
const TAG_GHOST_REFRESH: Tag = 103;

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

/// A per-particle value that ghost updates can carry. It travels as `Wire`, a type MPI knows
/// (`Equivalence`), so values arrive bit-exactly.
pub trait GhostValue: Copy {
    type Wire: Equivalence + Copy + Default;
    fn to_wire(self) -> Self::Wire;
    fn from_wire(w: Self::Wire) -> Self;
}

macro_rules! ghost_value_as_itself {
    ($($t:ty),*) => {$(
        impl GhostValue for $t {
            type Wire = $t;
            fn to_wire(self) -> $t {
                self
            }
            fn from_wire(w: $t) -> $t {
                w
            }
        }
    )*};
}
ghost_value_as_itself!(f64, u64, i32, u8);

/// A [`Vec3`] on the wire: the vector type is nalgebra's, on which this crate cannot implement
/// `Equivalence`.
#[derive(Equivalence, Clone, Copy, Default)]
pub struct Xyz([f64; 3]);

impl GhostValue for Vec3 {
    type Wire = Xyz;
    fn to_wire(self) -> Xyz {
        Xyz(self.into())
    }
    fn from_wire(w: Xyz) -> Vec3 {
        Vec3::from(w.0)
    }
}

/// One particle as it travels in a migration or a ghost build. Every field is 8 bytes wide, so the
/// struct has no padding and a slice of records is exactly what its MPI datatype describes (Open MPI
/// does not round a struct datatype's extent up to the struct's alignment).
#[derive(Equivalence, Clone, Copy, Default)]
#[repr(C)]
struct Record {
    pos: [f64; 3],
    vel: [f64; 3],
    body: [f64; 3],
    pressure: f64,
    id: u64,
    /// `Kind as u64`.
    kind: u64,
}

const _: () = assert!(std::mem::size_of::<Record>() == 12 * 8);

fn kind_from(v: u64) -> Option<Kind> {
    match v {
        0 => Some(Kind::Fluid),
        1 => Some(Kind::Wall),
        2 => Some(Kind::Dummy),
        _ => None,
    }
}

/// Particle `i` as a record.
fn record(p: &Particles, i: usize) -> Record {
    Record {
        pos: p.pos[i].into(),
        vel: p.vel[i].into(),
        body: p.body[i].into(),
        pressure: p.pressure[i],
        id: p.id[i],
        kind: p.kind[i] as u64,
    }
}

/// Appends the particles of `records` to `p`.
fn unpack_particles(
    p: &mut Particles,
    records: &[Record],
    rank: usize,
    from: usize,
) -> Result<(), DomainError> {
    for r in records {
        let kind = kind_from(r.kind).ok_or(DomainError::BadKind {
            rank,
            from,
            value: r.kind,
        })?;
        p.push(
            Vec3::from(r.body),
            Vec3::from(r.pos),
            Vec3::from(r.vel),
            kind,
            r.id,
        );
        if let Some(last) = p.pressure.last_mut() {
            *last = r.pressure;
        }
    }
    Ok(())
}

/// Which owned particles went to each neighbour and how many ghosts came back, for value-only updates.
#[derive(Debug, Clone, Default)]
struct GhostSet {
    send_left: Vec<usize>,
    send_right: Vec<usize>,
    recv_left: usize,
    recv_right: usize,
    n_owned: usize,
}

pub struct Domain {
    /// The caller's communicator, for the collectives and for `comm()`.
    comm: SimpleCommunicator,
    /// A private duplicate for point-to-point traffic, so our messages never match anyone else's.
    p2p: SimpleCommunicator,
    rank: usize,
    size: usize,
    x_min: f64,
    x_max: f64,
    bounds: Vec<f64>,
    ghosts: Option<GhostSet>,
    /// Particles that changed rank in the last `migrate`, all ranks.
    migrated: u64,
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

    /// Keeps only the particles of my slab (all ranks built the same full lattice). Not collective.
    pub fn distribute(&self, p: &mut Particles) {
        p.truncate_ghosts();
        let keep: Vec<bool> = (0..p.n_owned)
            .map(|i| self.owner_of(p.body[i].x) == self.rank)
            .collect();
        p.retain_owned(|i| keep[i]);
    }

    /// Sends every owned particle whose body x is outside my slab to its owner, whichever rank that is
    /// (an all-to-all, so it also serves after `rebalance` or `set_bounds`). Drops the ghosts first,
    /// keeps ids and all fields, and checks that the global count is conserved. Collective; on error
    /// every rank returns `Err`. Afterwards `p.n_owned == p.len()`.
    pub fn migrate(&mut self, p: &mut Particles) -> Result<(), DomainError> {
        self.ghosts = None;
        p.truncate_ghosts();
        let n = p.n_owned;
        let before = self.sum_u64(n as u64);

        let mut local_err = None;
        let mut dest = vec![self.rank; n];
        for (i, d) in dest.iter_mut().enumerate() {
            let x = p.body[i].x;
            if !x.is_finite() {
                local_err = Some(DomainError::NonFiniteBody {
                    rank: self.rank,
                    id: p.id[i],
                    x,
                });
                break;
            }
            *d = self.owner_of(x);
        }
        let mut out: Vec<Vec<Record>> = vec![Vec::new(); self.size];
        if local_err.is_none() {
            for (i, &d) in dest.iter().enumerate() {
                if d != self.rank {
                    out[d].push(record(p, i));
                }
            }
            let records = out.iter().map(Vec::len).sum::<usize>();
            if records > Count::MAX as usize {
                local_err = Some(DomainError::MessageTooLarge {
                    rank: self.rank,
                    what: "migrate",
                    records,
                });
            }
        }
        self.agree(local_err, "migrate")?;

        let leavers = out.iter().map(Vec::len).sum::<usize>() as u64;
        self.migrated = self.sum_u64(leavers);
        let send_counts: Vec<Count> = out.iter().map(|b| b.len() as Count).collect();
        let mut recv_counts: Vec<Count> = vec![0; self.size];
        self.comm
            .all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let total_recv: usize = recv_counts.iter().map(|&c| c.max(0) as usize).sum();
        let local_err =
            (total_recv > Count::MAX as usize).then_some(DomainError::MessageTooLarge {
                rank: self.rank,
                what: "migrate",
                records: total_recv,
            });
        self.agree(local_err, "migrate")?;

        // One spare record each: a buffer is then never empty (an empty Vec's dangling pointer may be
        // 0x1, which Open MPI reads as MPI_IN_PLACE).
        let mut send_buf: Vec<Record> = out.concat();
        send_buf.push(Record::default());
        let send_displs = displacements(&send_counts);
        let recv_displs = displacements(&recv_counts);
        let mut recv_buf = vec![Record::default(); total_recv + 1];
        {
            let send = Partition::new(&send_buf[..], &send_counts[..], &send_displs[..]);
            let mut recv = PartitionMut::new(&mut recv_buf[..], &recv_counts[..], &recv_displs[..]);
            self.comm.all_to_all_varcount_into(&send, &mut recv);
        }

        p.retain_owned(|i| dest[i] == self.rank);
        let mut local_err = None;
        for from in 0..self.size {
            let a = recv_displs[from] as usize;
            let b = a + recv_counts[from] as usize;
            if let Err(e) = unpack_particles(p, &recv_buf[a..b], self.rank, from) {
                local_err = Some(e);
                break;
            }
        }
        p.n_owned = p.len();
        if local_err.is_none() {
            if let Some(i) = (0..p.n_owned).find(|&i| self.owner_of(p.body[i].x) != self.rank) {
                local_err = Some(DomainError::Misplaced {
                    rank: self.rank,
                    id: p.id[i],
                    x: p.body[i].x,
                    owner: self.owner_of(p.body[i].x),
                });
            }
        }
        let after = self.sum_u64(p.n_owned as u64);
        if local_err.is_none() && after != before {
            local_err = Some(DomainError::CountNotConserved {
                rank: self.rank,
                before,
                after,
            });
        }
        self.agree(local_err, "migrate")
    }

    /// Rebuilds the ghost layer: appends after the owned particles copies of every neighbour-owned
    /// particle with body x within `width` of my slab (from the left neighbour first, then the right),
    /// and remembers what was sent so `update_ghosts_*` need send values only. Exchanges with rank - 1
    /// and rank + 1 only, so every interior slab must be at least `width` wide; otherwise all ranks get
    /// `SlabThinnerThanHalo` rather than silently missing neighbours. Collective.
    pub fn build_ghosts(&mut self, p: &mut Particles, width: f64) -> Result<(), DomainError> {
        self.ghosts = None;
        p.truncate_ghosts();
        let local_err = if width.is_finite() && width >= 0.0 {
            None
        } else {
            Some(DomainError::InvalidWidth {
                rank: self.rank,
                width,
            })
        };
        self.agree(local_err, "build_ghosts")?;
        // The bounds are the same on every rank, so this verdict is too.
        for slab in 1..self.size.saturating_sub(1) {
            let slab_width = self.bounds[slab + 1] - self.bounds[slab];
            if slab_width < width {
                return Err(DomainError::SlabThinnerThanHalo {
                    rank: self.rank,
                    slab,
                    slab_width,
                    halo: width,
                });
            }
        }

        let n = p.n_owned;
        let lo = self.bounds[self.rank];
        let hi = self.bounds[self.rank + 1];
        let mut set = GhostSet {
            n_owned: n,
            ..Default::default()
        };
        if self.rank > 0 {
            set.send_left = (0..n).filter(|&i| p.body[i].x <= lo + width).collect();
        }
        if self.rank + 1 < self.size {
            set.send_right = (0..n).filter(|&i| p.body[i].x >= hi - width).collect();
        }
        let pack = |list: &[usize]| list.iter().map(|&i| record(p, i)).collect::<Vec<_>>();
        let (to_left, to_right) = (pack(&set.send_left), pack(&set.send_right));
        let (from_left, from_right) = self.exchange(to_left, to_right, TAG_GHOST_BUILD);

        let mut local_err = None;
        for (records, from) in [
            (&from_left, self.rank.wrapping_sub(1)),
            (&from_right, self.rank + 1),
        ] {
            if let Err(e) = unpack_particles(p, records, self.rank, from) {
                local_err = Some(e);
            }
        }
        set.recv_left = from_left.len();
        set.recv_right = from_right.len();
        self.agree(local_err, "build_ghosts")?;
        self.ghosts = Some(set);
        Ok(())
    }

    /// Refreshes the ghost entries of one field (laid out like the particles: `n_owned` owned values,
    /// then the ghosts of the last `build_ghosts`) from their owners. Neighbour-only and not globally
    /// synchronising; on a layout mismatch it still completes its exchange (sending nothing), so the
    /// neighbours fail with `MessageSize` instead of hanging.
    pub fn update_ghosts<T: GhostValue>(
        &self,
        field: &mut [T],
        n_owned: usize,
    ) -> Result<(), DomainError> {
        let empty = GhostSet::default();
        let set = self.ghosts.as_ref().unwrap_or(&empty);
        let n_ghost = set.recv_left + set.recv_right;
        let mut local_err = None;
        if self.ghosts.is_none() && self.size > 1 {
            local_err = Some(DomainError::NoGhostSet { rank: self.rank });
        } else if self.ghosts.is_some()
            && (n_owned != set.n_owned || field.len() != set.n_owned + n_ghost)
        {
            local_err = Some(DomainError::FieldLayout {
                rank: self.rank,
                len: field.len(),
                n_owned,
                expected_owned: set.n_owned,
                expected_ghosts: n_ghost,
            });
        }
        if self.size == 1 {
            return match local_err {
                Some(e) => Err(e),
                None => Ok(()),
            };
        }
        let can_send = self.ghosts.is_some() && field.len() >= set.n_owned;
        let pack = |list: &[usize]| -> Vec<T::Wire> {
            if can_send {
                list.iter().map(|&i| field[i].to_wire()).collect()
            } else {
                Vec::new()
            }
        };
        let (to_left, to_right) = (pack(&set.send_left), pack(&set.send_right));
        let (from_left, from_right) = self.exchange(to_left, to_right, TAG_GHOST_UPDATE);
        if let Some(e) = local_err {
            return Err(e);
        }
        for (values, count, from) in [
            (&from_left, set.recv_left, self.rank.wrapping_sub(1)),
            (&from_right, set.recv_right, self.rank + 1),
        ] {
            if values.len() != count {
                return Err(DomainError::MessageSize {
                    rank: self.rank,
                    what: "update_ghosts",
                    from,
                    got: values.len(),
                    expected: count,
                });
            }
        }
        let ghosts = &mut field[set.n_owned..];
        for (g, &v) in ghosts.iter_mut().zip(from_left.iter().chain(&from_right)) {
            *g = T::from_wire(v);
        }
        Ok(())
    }

    /// Brings every ghost of the last `build_ghosts` up to date from its owner: position, velocity, body
    /// position and pressure, the fields of a ghost that a step changes (its id and kind are checked, not
    /// copied). For a step that keeps the particle set and ghost set of an earlier build, in place of
    /// `migrate` + `build_ghosts`. Collective: a layout or id mismatch is an error on every rank.
    pub fn refresh_ghosts(&self, p: &mut Particles) -> Result<(), DomainError> {
        let empty = GhostSet::default();
        let set = self.ghosts.as_ref().unwrap_or(&empty);
        let n_ghost = set.recv_left + set.recv_right;
        let mut local_err = None;
        if self.ghosts.is_none() {
            local_err = Some(DomainError::NoGhostSet { rank: self.rank });
        } else if p.n_owned != set.n_owned || p.len() != set.n_owned + n_ghost {
            local_err = Some(DomainError::FieldLayout {
                rank: self.rank,
                len: p.len(),
                n_owned: p.n_owned,
                expected_owned: set.n_owned,
                expected_ghosts: n_ghost,
            });
        }
        self.agree(local_err, "refresh_ghosts")?;
        if self.size == 1 {
            return Ok(());
        }
        let pack = |list: &[usize]| list.iter().map(|&i| record(p, i)).collect::<Vec<_>>();
        let (to_left, to_right) = (pack(&set.send_left), pack(&set.send_right));
        let (from_left, from_right) = self.exchange(to_left, to_right, TAG_GHOST_REFRESH);
        let mut local_err = None;
        for (records, count, from) in [
            (&from_left, set.recv_left, self.rank.wrapping_sub(1)),
            (&from_right, set.recv_right, self.rank + 1),
        ] {
            if records.len() != count {
                local_err = Some(DomainError::MessageSize {
                    rank: self.rank,
                    what: "refresh_ghosts",
                    from,
                    got: records.len(),
                    expected: count,
                });
            }
        }
        if local_err.is_none() {
            let sources = std::iter::repeat_n(self.rank.wrapping_sub(1), set.recv_left)
                .chain(std::iter::repeat_n(self.rank + 1, set.recv_right));
            for ((g, r), from) in (set.n_owned..)
                .zip(from_left.iter().chain(&from_right))
                .zip(sources)
            {
                if p.id[g] != r.id || p.kind[g] as u64 != r.kind {
                    local_err = Some(DomainError::GhostMismatch {
                        rank: self.rank,
                        index: g,
                        held: p.id[g],
                        sent: r.id,
                        from,
                    });
                    break;
                }
                p.pos[g] = Vec3::from(r.pos);
                p.vel[g] = Vec3::from(r.vel);
                p.body[g] = Vec3::from(r.body);
                p.pressure[g] = r.pressure;
            }
        }
        self.agree(local_err, "refresh_ghosts")
    }

    pub fn update_ghosts_f64(&self, field: &mut [f64], n_owned: usize) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    pub fn update_ghosts_vec3(
        &self,
        field: &mut [Vec3],
        n_owned: usize,
    ) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    pub fn update_ghosts_i32(&self, field: &mut [i32], n_owned: usize) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    pub fn update_ghosts_u8(&self, field: &mut [u8], n_owned: usize) -> Result<(), DomainError> {
        self.update_ghosts(field, n_owned)
    }

    /// Number of ghosts of the current ghost set (0 before `build_ghosts`).
    pub fn n_ghosts(&self) -> usize {
        self.ghosts
            .as_ref()
            .map_or(0, |g| g.recv_left + g.recv_right)
    }

    pub fn sum_f64(&self, v: f64) -> f64 {
        let mut r = 0.0;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::sum());
        r
    }

    pub fn max_f64(&self, v: f64) -> f64 {
        let mut r = 0.0;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::max());
        r
    }

    pub fn min_f64(&self, v: f64) -> f64 {
        let mut r = 0.0;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::min());
        r
    }

    /// Element-wise sum over ranks, in place (the same length on every rank).
    pub fn sum_f64s(&self, v: &mut [f64]) {
        let send = v.to_vec();
        self.comm
            .all_reduce_into(&send[..], v, SystemOperation::sum());
    }

    /// Element-wise maximum over ranks, in place (the same length on every rank).
    pub fn max_f64s(&self, v: &mut [f64]) {
        let send = v.to_vec();
        self.comm
            .all_reduce_into(&send[..], v, SystemOperation::max());
    }

    pub fn sum_u64(&self, v: u64) -> u64 {
        let mut r = 0u64;
        self.comm
            .all_reduce_into(&v, &mut r, SystemOperation::sum());
        r
    }

    /// Sum of `v` over the ranks below mine (0 on rank 0): my offset in a global numbering.
    pub fn exclusive_scan_u64(&self, v: u64) -> u64 {
        let mut r = 0u64;
        self.comm
            .exclusive_scan_into(&v, &mut r, SystemOperation::sum());
        // MPI leaves rank 0's result undefined.
        if self.rank == 0 {
            0
        } else {
            r
        }
    }

    /// Overwrites `values` on every rank with root's (same length everywhere), e.g. the tank pose.
    pub fn broadcast_f64s(&self, root: usize, values: &mut [f64]) {
        self.comm
            .process_at_rank(root as i32)
            .broadcast_into(values);
    }

    /// True on every rank if any rank passed true.
    pub fn any(&self, flag: bool) -> bool {
        let mut r = 0i32;
        self.comm
            .all_reduce_into(&(flag as i32), &mut r, SystemOperation::max());
        r != 0
    }

    /// Lowest rank that passed true, agreed by all.
    fn first_failing(&self, flag: bool) -> Option<usize> {
        let mine = if flag {
            self.rank as i32
        } else {
            self.size as i32
        };
        let mut r = 0i32;
        self.comm
            .all_reduce_into(&mine, &mut r, SystemOperation::min());
        ((r as usize) < self.size).then_some(r as usize)
    }

    /// Turns a local error into an error on every rank. Collective.
    fn agree(&self, local: Option<DomainError>, what: &'static str) -> Result<(), DomainError> {
        match (self.first_failing(local.is_some()), local) {
            (_, Some(e)) => Err(e),
            (Some(failed), None) => Err(DomainError::Remote {
                rank: self.rank,
                failed,
                what,
            }),
            (None, None) => Ok(()),
        }
    }

    /// max / mean of the per-rank weights (1 when the total is 0). Collective.
    pub fn imbalance(&self, local_weight: f64) -> f64 {
        let total = self.sum_f64(local_weight);
        let max = self.max_f64(local_weight);
        if total > 0.0 {
            max / (total / self.size as f64)
        } else {
            1.0
        }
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
    fn exchange<T: Equivalence + Copy + Default>(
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

fn displacements(counts: &[Count]) -> Vec<Count> {
    let mut d = Vec::with_capacity(counts.len());
    let mut acc: Count = 0;
    for &c in counts {
        d.push(acc);
        acc += c;
    }
    d
}
