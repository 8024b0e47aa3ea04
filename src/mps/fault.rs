//! Runtime-failure support: the number-density collapse criterion, collective location of the particle a
//! diagnostic names, and the test-only fault-injection hooks that `Fluid::step` calls between its phases.
//!
//! **Fault injection (test only).** `MPS_INJECT_FAULT=KIND@step=N[,rank=R]` makes rank R (every rank if
//! omitted) plant a fault in step N (0-based, the step that starts at step count N), so the tests can check
//! that every failure mode is detected on the rank that sees it, agreed by all ranks, reported and
//! cleaned up without a hang. KIND is one of `nan` (a NaN velocity), `escape` (a particle moved out of the
//! tank), `collapse` (a number-density collapse), `ppe` (a NaN in the PPE right-hand side, so the solve
//! diverges) and `dt` (a 1e6 m/s particle, so the CFL step collapses; needs `dt_policy = "cfl"`), `kick` (a 1e3 m/s
//! particle, once), `throw` (the same, 1.5 m below the tank, past what the wall guard mirrors back, once) and
//! `cross` (a particle moved 0.6 l0 down, just across the bottom at its own speed, once). The
//! variable is read once when a run starts; it is not meant for production runs.

use crate::base::geometry::Vec3;
use crate::mps::neighbors::WeightedList;
use crate::mps::step::Fluid;
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use mpi::traits::{Communicator, CommunicatorCollectives, Root};

/// Environment variable of the test-only fault injection.
pub const INJECT_ENV: &str = "MPS_INJECT_FAULT";

/// A fluid particle with fewer than this fraction of n0...
pub const COLLAPSE_DENSITY: f64 = 0.35;
/// ...while it keeps at least this fraction of the lattice's neighbour count within the radius sits in
/// a hole: its near neighbours are gone although it is surrounded (removing the 8 nearest lattice
/// neighbours in 2D at re = 3.1 l0 leaves 0.31 n0 with 0.71 of the count). A free-surface particle keeps
/// about half the neighbours and a splash fewer, so normal splashing does not trigger it.
pub const COLLAPSE_NEIGHBOURS: f64 = 0.7;

/// A collapse stops the run when at least this fraction of the fluid particles (and at least
/// [`COLLAPSE_MIN_PARTICLES`]) sit in holes at once: a single hole is a local defect that the free-surface
/// treatment absorbs (a 100-period run at 5x dt met one at 7.6 s), a collapse of the particle
/// distribution produces many.
pub const COLLAPSE_FRACTION: f64 = 0.01;
pub const COLLAPSE_MIN_PARTICLES: u64 = 3;

/// True when `holes` particles in holes among `fluid` fluid particles make a collapse.
pub fn collapse_is_global(holes: u64, fluid: u64) -> bool {
    holes >= COLLAPSE_MIN_PARTICLES && holes as f64 >= COLLAPSE_FRACTION * fluid as f64
}

/// Sums two counters over all ranks in one reduction. Collective.
pub fn sum_pair(domain: &Domain, a: u64, b: u64) -> (u64, u64) {
    let mine = [a, b];
    let mut all = [0u64; 2];
    domain.comm().all_reduce_into(
        &mine[..],
        &mut all[..],
        mpi::collective::SystemOperation::sum(),
    );
    (all[0], all[1])
}

/// The number-density collapse test of one fluid particle: `n` its number density, `count` its
/// neighbours (any kind) within the radius, `n0` and `count0` the ideal lattice's values.
pub fn density_collapsed(n: f64, count: usize, n0: f64, count0: usize) -> bool {
    n < COLLAPSE_DENSITY * n0 && count as f64 >= COLLAPSE_NEIGHBOURS * count0 as f64
}

/// Neighbours of a lattice point within `re` (0 < r < re) in the ideal lattice of spacing l0.
pub fn lattice_neighbour_count(dim: usize, l0: f64, re: f64) -> usize {
    crate::mps::operators::lattice_sites(dim, l0, re / l0)
        .filter(|s| s.norm() < re)
        .count()
}

/// What an injected fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    Nan,
    Escape,
    Collapse,
    Ppe,
    Dt,
    /// One fluid particle at 1e3 m/s after the collisions, once: a Courant violation that a retried
    /// step (which starts from the state before the kick) no longer meets.
    Kick,
    /// A kick that also puts the particle past the bottom wall, once: one step's pressure throwing a
    /// particle through a wall, which a retried, shorter step no longer meets.
    Throw,
    /// One fluid particle moved 0.6 l0 down, just across the bottom wall at its own slow speed, once:
    /// a wall crossing that the wall guard mirrors back, or, with mirror walls, a retried step no
    /// longer meets.
    Cross,
}

/// A parsed `MPS_INJECT_FAULT`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Injection {
    pub kind: FaultKind,
    pub step: u64,
    /// None: every rank.
    pub rank: Option<usize>,
}

impl Injection {
    /// Parses `KIND@step=N[,rank=R]`.
    pub fn parse(s: &str) -> Result<Injection, String> {
        let bad = |why: &str| {
            format!("{INJECT_ENV}={s:?}: {why} (expected KIND@step=N[,rank=R], KIND one of nan, escape, collapse, ppe, dt, kick, throw, cross)")
        };
        let (kind, rest) = s.split_once('@').ok_or_else(|| bad("no '@'"))?;
        let kind = match kind.trim() {
            "nan" => FaultKind::Nan,
            "escape" => FaultKind::Escape,
            "collapse" => FaultKind::Collapse,
            "ppe" => FaultKind::Ppe,
            "dt" => FaultKind::Dt,
            "kick" => FaultKind::Kick,
            "throw" => FaultKind::Throw,
            "cross" => FaultKind::Cross,
            _ => return Err(bad("unknown kind")),
        };
        let (mut step, mut rank) = (None, None);
        for part in rest.split(',') {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| bad("expected key=value"))?;
            let v: u64 = v.trim().parse().map_err(|_| bad("not a whole number"))?;
            match k.trim() {
                "step" => step = Some(v),
                "rank" => rank = Some(v as usize),
                _ => return Err(bad("unknown key")),
            }
        }
        Ok(Injection {
            kind,
            step: step.ok_or_else(|| bad("step is required"))?,
            rank,
        })
    }

    /// Reads the environment once (None when unset).
    pub fn from_env() -> Result<Option<Injection>, String> {
        match std::env::var(INJECT_ENV) {
            Ok(s) if !s.trim().is_empty() => Injection::parse(&s).map(Some),
            _ => Ok(None),
        }
    }

    /// True when this fault is due here and now.
    pub fn fires(inj: &Option<Injection>, kind: FaultKind, step: u64, rank: usize) -> bool {
        inj.is_some_and(|i| i.kind == kind && i.step == step && i.rank.is_none_or(|r| r == rank))
    }

    fn due(&self, kind: FaultKind, step: u64, rank: usize) -> bool {
        Injection::fires(&Some(*self), kind, step, rank)
    }

    // The hooks `Fluid::step` calls between its phases; each does nothing unless its fault is due.

    /// `collapse`, after the number density: a hole (n x 0.1) around every surrounded fluid particle of
    /// this rank (`kind` the owned particles, `near` their pairs in the number-density radius).
    pub fn plant_hole(
        &self,
        step: u64,
        rank: usize,
        kind: &[Kind],
        near: &WeightedList,
        count0: usize,
        number_density: &mut [f64],
    ) {
        if !self.due(FaultKind::Collapse, step, rank) {
            return;
        }
        for (i, n) in number_density.iter_mut().enumerate().take(kind.len()) {
            let surrounded = near.of(i).0.len() as f64 >= COLLAPSE_NEIGHBOURS * count0 as f64;
            if kind[i] == Kind::Fluid && surrounded {
                *n *= 0.1;
            }
        }
    }

    /// `ppe`, after the assembly: a NaN in this rank's first right-hand side entry, so the solve diverges.
    pub fn plant_bad_rhs(&self, step: u64, rank: usize, rhs: &mut [f64]) {
        if self.due(FaultKind::Ppe, step, rank) {
            if let Some(b) = rhs.first_mut() {
                *b = f64::NAN;
            }
        }
    }

    /// `nan` or `escape`, after the corrector and collisions: a NaN velocity, or a particle moved 10 m up
    /// out of any tank, on the first owned fluid particle (`kind` the owned particles).
    pub fn plant_bad_particle(
        &self,
        step: u64,
        rank: usize,
        l0: f64,
        kind: &[Kind],
        pos: &mut [Vec3],
        vel: &mut [Vec3],
    ) {
        let Some(i) = kind.iter().position(|&k| k == Kind::Fluid) else {
            return;
        };
        if self.due(FaultKind::Nan, step, rank) {
            vel[i].x = f64::NAN;
        }
        if self.due(FaultKind::Escape, step, rank) {
            pos[i].y += 10.0;
        }
        if self.due(FaultKind::Kick, step, rank) {
            vel[i].x = 1e3;
        }
        if self.due(FaultKind::Throw, step, rank) {
            vel[i].y = -1e3;
            pos[i].y -= 1.5;
        }
        if self.due(FaultKind::Cross, step, rank) {
            pos[i].y -= 0.6 * l0;
        }
    }
}

/// The hook points of `Fluid::step`, between its phases: each plants the fault of [`Fluid::inject`]
/// when it is due, and does nothing otherwise (always, in a production run).
impl Fluid<'_> {
    /// After the number density, before the collapse test.
    pub(super) fn hook_after_density(&mut self, step: u64, rank: usize) {
        if let Some(inj) = self.inject {
            let kind = &self.p.kind[..self.p.n_owned];
            let n = &mut self.number_density;
            inj.plant_hole(step, rank, kind, &self.near, self.count0, n);
        }
    }

    /// After the PPE assembly, before the solve.
    pub(super) fn hook_after_assembly(&mut self, step: u64, rank: usize) {
        if let Some(inj) = self.inject {
            inj.plant_bad_rhs(step, rank, &mut self.sys.rhs);
        }
    }

    /// After the corrector and the collisions, before the guards and checks.
    pub(super) fn hook_after_collisions(&mut self, step: u64, rank: usize) {
        if let Some(inj) = self.inject {
            let kind = &self.p.kind[..self.p.n_owned];
            let l0 = self.params.l0;
            inj.plant_bad_particle(step, rank, l0, kind, &mut self.p.pos, &mut self.p.vel);
            let once = matches!(
                inj.kind,
                FaultKind::Kick | FaultKind::Throw | FaultKind::Cross
            );
            if once && inj.step == step {
                // Once: the retried step must not meet it again.
                self.inject = None;
            }
        }
    }
}

/// A particle a diagnostic points at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Located {
    pub value: f64,
    pub id: u64,
    pub pos: Vec3,
    pub rank: usize,
}

/// The candidate with the largest `value` over all ranks (NaN counts as the largest), or None if no
/// rank had one. Collective.
pub fn global_argmax(domain: &Domain, local: Option<(f64, u64, Vec3)>) -> Option<Located> {
    let comm = domain.comm();
    let mine = match local {
        Some((v, id, p)) => [1.0, v, id as f64, p.x, p.y, p.z],
        None => [0.0; 6],
    };
    let mut all = vec![0.0f64; 6 * comm.size() as usize];
    comm.all_gather_into(&mine[..], &mut all[..]);
    let key = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    all.chunks(6)
        .enumerate()
        .filter(|(_, c)| c[0] != 0.0)
        .max_by(|a, b| key(a.1[1]).total_cmp(&key(b.1[1])))
        .map(|(rank, c)| Located {
            value: c[1],
            id: c[2] as u64,
            pos: Vec3::new(c[3], c[4], c[5]),
            rank,
        })
}

/// Agrees on a local diagnostic: if any rank has one, every rank returns the lowest such rank and its
/// message. Collective.
pub fn agree_message(domain: &Domain, local: Option<String>) -> Option<(usize, String)> {
    let comm = domain.comm();
    let size = comm.size();
    let mine = if local.is_some() { comm.rank() } else { size };
    let mut first = size;
    comm.all_reduce_into(&mine, &mut first, mpi::collective::SystemOperation::min());
    if first >= size {
        return None;
    }
    let root = comm.process_at_rank(first);
    let bytes = local.unwrap_or_default().into_bytes();
    let mut len = bytes.len() as u64;
    root.broadcast_into(&mut len);
    // One extra byte, so the buffer is never empty (Open MPI reads a dangling empty slice as IN_PLACE).
    let mut buf = vec![0u8; len as usize + 1];
    if comm.rank() == first {
        buf[..bytes.len()].copy_from_slice(&bytes);
    }
    root.broadcast_into(&mut buf[..]);
    buf.pop();
    Some((first as usize, String::from_utf8_lossy(&buf).into_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mps::operators::{kernel, LatticeConstants};

    /// Number density and neighbour count of the origin among `pts` (lattice units).
    fn nd(pts: &[(i64, i64)], re: f64) -> (f64, usize) {
        let (mut n, mut c) = (0.0, 0);
        for &(i, j) in pts {
            let r = ((i * i + j * j) as f64).sqrt();
            if r > 0.0 && r < re {
                n += kernel(r, re);
                c += 1;
            }
        }
        (n, c)
    }

    #[test]
    fn collapse_criterion_on_lattice_configurations() {
        let re = 3.1;
        let c = LatticeConstants::new(2, 1.0, re);
        let count0 = lattice_neighbour_count(2, 1.0, re);
        let full: Vec<(i64, i64)> = (-4..=4)
            .flat_map(|i| (-4..=4).map(move |j| (i, j)))
            .collect();
        let (n, k) = nd(&full, re);
        assert_eq!(k, count0);
        assert!((n - c.n0).abs() < 1e-9 * c.n0);
        assert!(!density_collapsed(n, k, c.n0, count0), "ideal lattice");
        // Flat free surface: the half plane j <= 0.
        let half: Vec<_> = full.iter().copied().filter(|p| p.1 <= 0).collect();
        let (n, k) = nd(&half, re);
        assert!(
            !density_collapsed(n, k, c.n0, count0),
            "free surface n/n0 = {}",
            n / c.n0
        );
        // A splash of three particles.
        let (n, k) = nd(&[(0, 0), (1, 0), (0, 1)], re);
        assert!(!density_collapsed(n, k, c.n0, count0), "droplet");
        // A hole: the 8 nearest neighbours gone, the rest intact.
        let hole: Vec<_> = full
            .iter()
            .copied()
            .filter(|p| p.0 * p.0 + p.1 * p.1 > 2)
            .collect();
        let (n, k) = nd(&hole, re);
        assert!(
            density_collapsed(n, k, c.n0, count0),
            "hole n/n0 = {}, {k}/{count0}",
            n / c.n0
        );
    }

    #[test]
    fn one_hole_is_a_defect_many_are_a_collapse() {
        assert!(!collapse_is_global(1, 1000));
        assert!(!collapse_is_global(2, 100));
        assert!(collapse_is_global(3, 100));
        assert!(!collapse_is_global(9, 1000));
        assert!(collapse_is_global(10, 1000));
    }

    #[test]
    fn injection_spec_parses_and_rejects() {
        let i = Injection::parse("nan@step=5,rank=1").unwrap();
        assert_eq!(
            i,
            Injection {
                kind: FaultKind::Nan,
                step: 5,
                rank: Some(1)
            }
        );
        assert!(Injection::fires(&Some(i), FaultKind::Nan, 5, 1));
        assert!(!Injection::fires(&Some(i), FaultKind::Nan, 5, 0));
        assert!(!Injection::fires(&Some(i), FaultKind::Ppe, 5, 1));
        let j = Injection::parse("ppe@step=0").unwrap();
        assert!(Injection::fires(&Some(j), FaultKind::Ppe, 0, 3));
        for bad in [
            "nan",
            "boom@step=1",
            "nan@step=x",
            "nan@rank=1",
            "nan@when=1",
        ] {
            assert!(Injection::parse(bad).is_err(), "{bad}");
        }
    }
}
