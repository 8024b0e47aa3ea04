//! Neighbour lists, ghost layer and ownership kept over several steps: a Verlet skin.
//!
//! The lists hold every pair within `re_max + skin` when they are built (crate::mps::step), and every
//! operator tests the distance again at the positions it works at. They are rebuilt only when a particle
//! may have moved half the skin since the last build (`numerics.list_rebuild = "skin"`), or every step
//! (`"every_step"`); a rebuild migrates, rebuilds the ghost layer, the scene and the lists.
//!
//! **Why half the skin.** Distances are measured in the body frame: the roll is a rigid motion, so a
//! pair's world distance equals its body-frame distance at every instant, and boundary particles do not
//! move in the body frame. If every particle is within skin/2 of where it was at the build (body frame),
//! a pair now closer than re_max was closer than re_max + skin then, so the list holds it.
//!
//! **Where it is checked.** The lists are used at r^n (viscosity), at r* (density, surface, PPE,
//! gradient, wall pressure) and at r^(n+1) (the Lind shift and the dynamic stabilisation; the surge-front
//! diagnostic after the step relies on the next step's check). At the start
//! of the step the displacement d_i since the build is known exactly; the coming move to r* is, in the
//! body frame, dt |u_i - w_i| plus terms of order dt^2 (gravity, viscosity, the tank's acceleration), w
//! the tank's rigid velocity at the particle. A full rebuild is done when max_i (d_i + dt (|u_i - w_i| +
//! dt g)) > skin/2. That is a prediction, so the displacement is measured again where the lists are used
//! at moved positions (r*, and r^(n+1) when the shift or the stabilisation run): if it exceeds skin/2
//! there, the lists alone are rebuilt on the current ghost layer and a full rebuild is due at the next
//! step. All these decisions are reductions over the ranks, so every rank rebuilds together.
//!
//! **Why the ghost layer still covers.** Between full rebuilds no particle changes rank: one that crossed
//! a slab cut stays with its old rank. The ghost layer of width W = re_max + 2 skin was built from body
//! x at the build. A pair (i on rank A, j on rank B beyond the cut at x_c) closer than re_max now, with
//! i and j moved at most d_i, d_j since the build: i was on A's side, so j is now within x_c + d_i +
//! re_max and was within x_c + d_i + d_j + re_max of the cut then, which is inside W while d_i + d_j <=
//! 2 skin. The checks keep each d within skin/2 wherever the lists are used. Only after a mid-step
//! rebuild of the lists alone does the ghost layer's own displacement exceed that, by the moves of the
//! rest of that step (the pressure correction, a shift capped at 0.05 l0, a collision), and the next
//! step rebuilds it in full: d stays near 0.15 l0 against the 0.4 l0 the halo allows.
//!
//! **Restarts.** A checkpoint keeps the positions of the last build ([`ListReference`]); a restart at the
//! same number of ranks rebuilds the ghost layer and the lists from them without migrating, so it
//! continues exactly as the uninterrupted run, which kept them.

use crate::base::geometry::{Pose, Vec3};
use crate::config::case::ListRebuild;
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::{Kind, Particles};
use crate::solver::stages::Timed;

/// The owned particles' positions at the last build of the lists, in storage order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ListReference {
    /// World positions, m.
    pub pos: Vec<Vec3>,
    /// Body-frame positions, m (what the displacement is measured from).
    pub body: Vec<Vec3>,
}

/// When the lists, the ghost layer and the ownership are rebuilt.
#[derive(Debug, Clone, Default)]
pub struct Verlet {
    pub policy: ListRebuild,
    /// Positions at the last build (owned particles).
    reference: ListReference,
    /// A full rebuild is due at the next step start, whatever the displacements: the particle set
    /// changed (first step, rebalance, a restored or replaced set) or the lists were rebuilt mid-step.
    pending: bool,
    /// `reference` came from a checkpoint: the next step first rebuilds the ghosts and lists at it.
    resume: bool,
    /// Full rebuilds, and rebuilds of the lists alone mid-step, so far.
    pub full_rebuilds: u64,
    pub list_rebuilds: u64,
}

impl Verlet {
    pub fn new(policy: ListRebuild) -> Verlet {
        Verlet {
            policy,
            pending: true,
            ..Default::default()
        }
    }
}

/// The largest predicted body-frame displacement at r* of the fluid among the first `reference.len()`
/// particles, from their reference: max_i d_i + dt (|u_i - w_i| + dt g), d_i = |body_i - reference_i|,
/// w_i the tank's rigid velocity at r_i (`pose` the tank's pose at r^n). Boundary particles, fixed in
/// the body frame, never count.
pub fn predicted_displacement(
    p: &Particles,
    reference: &[Vec3],
    pose: &Pose,
    dt: f64,
    gravity: f64,
) -> f64 {
    let mut worst: f64 = 0.0;
    for (i, r) in reference.iter().enumerate() {
        if p.kind[i] == Kind::Fluid {
            let d = (p.body[i] - r).norm();
            let w = pose.rigid_velocity(&p.pos[i]);
            worst = worst.max(d + dt * ((p.vel[i] - w).norm() + dt * gravity));
        }
    }
    worst
}

/// The largest body-frame displacement of the fluid among the first `reference.len()` particles from
/// their reference, with the tank at `pose` now (the world positions are current, the body positions
/// may not be).
pub fn displacement(p: &Particles, reference: &[Vec3], pose: &Pose) -> f64 {
    let mut worst: f64 = 0.0;
    for (i, r) in reference.iter().enumerate() {
        if p.kind[i] == Kind::Fluid {
            worst = worst.max((pose.to_body(&p.pos[i]) - r).norm());
        }
    }
    worst
}

impl Fluid<'_> {
    /// Forces a full rebuild at the next step (the particles were changed from outside the step).
    pub fn invalidate_lists(&mut self) {
        self.verlet.pending = true;
        self.verlet.resume = false;
    }

    /// The positions of the last build, for a checkpoint; None when the next step rebuilds anyway.
    pub fn list_reference(&self) -> Option<&ListReference> {
        let v = &self.verlet;
        (v.policy == ListRebuild::Skin && !v.pending && v.reference.pos.len() == self.p.n_owned)
            .then_some(&v.reference)
    }

    /// Resumes the lists of a checkpoint (the same particles in the same order on the same ranks): the
    /// next step rebuilds the ghosts and lists at `reference` instead of migrating. Ignored (a full
    /// rebuild follows) if the lengths do not match the owned particles.
    pub fn resume_lists(&mut self, reference: ListReference) {
        let n = self.p.n_owned;
        if reference.pos.len() == n && reference.body.len() == n {
            self.verlet.reference = reference;
            self.verlet.pending = false;
            self.verlet.resume = true;
        }
    }

    /// Ownership, ghosts and lists at r^n: a full rebuild when due ([`Fluid::rebuild_due`]), otherwise
    /// the same ghosts refreshed from their owners (every field `build_ghosts` would have copied that a
    /// step changes: position, velocity, body position, pressure). Collective.
    pub(super) fn lists_at_rn(
        &mut self,
        domain: &mut Domain,
        dt: f64,
        pose: &Pose,
        step: u64,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        if std::mem::take(&mut self.verlet.resume) {
            self.rebuild_at_reference(domain, report)?;
        }
        if self.rebuild_due(domain, dt, pose, step) {
            self.full_rebuild(domain, step, report)?;
        } else {
            let t = Timed::start(&self.stages, |s| s.halo);
            domain.refresh_ghosts(&mut self.p)?;
            report.halo_s += t.stop();
        }
        Ok(())
    }

    /// True on every rank when a full rebuild is due at the start of a step: pending, every step by
    /// policy, a cell-sort step, or some particle predicted beyond half the skin at r* (module doc).
    /// Collective unless the answer is known without the particles.
    fn rebuild_due(&self, domain: &Domain, dt: f64, pose: &Pose, step: u64) -> bool {
        let v = &self.verlet;
        let sort_step = self.reorder_every > 0 && step.is_multiple_of(self.reorder_every);
        if v.pending || v.policy == ListRebuild::EveryStep || sort_step {
            return true;
        }
        let worst =
            predicted_displacement(&self.p, &v.reference.body, pose, dt, self.params.gravity);
        domain.max_f64(worst) > 0.5 * self.params.skin
    }

    /// Migration, the optional cell sort, the ghost layer, the scene and the lists, at the current
    /// positions, which become the reference. Collective.
    fn full_rebuild(
        &mut self,
        domain: &mut Domain,
        step: u64,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.migrate(&mut self.p)?;
        report.migrated = domain.last_migrated();
        if self.reorder_every > 0 && step.is_multiple_of(self.reorder_every) {
            self.p.sort_by_cell(self.nd.re.max(self.lap.re));
        }
        domain.build_ghosts(&mut self.p, self.halo_width)?;
        report.halo_s += t.stop();
        report.neighbors_s += self.build_lists();
        let n = self.p.n_owned;
        let r = &mut self.verlet.reference;
        r.pos.clear();
        r.pos.extend_from_slice(&self.p.pos[..n]);
        r.body.clear();
        r.body.extend_from_slice(&self.p.body[..n]);
        self.verlet.pending = false;
        self.verlet.full_rebuilds += 1;
        report.rebuilt_lists = true;
        Ok(())
    }

    /// The ghost layer, scene and lists exactly as the build that `reference` records made them: the
    /// owned particles are put back at their reference positions for the build (they are the particles
    /// that build saw, in its order, so no migration), then restored; their ghosts are refreshed next.
    /// Collective.
    fn rebuild_at_reference(
        &mut self,
        domain: &mut Domain,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        let n = self.p.n_owned;
        self.p.truncate_ghosts();
        let r = &mut self.verlet.reference;
        self.p.pos.swap_with_slice(&mut r.pos);
        self.p.body.swap_with_slice(&mut r.body);
        let t = Timed::start(&self.stages, |s| s.halo);
        let built = domain.build_ghosts(&mut self.p, self.halo_width);
        report.halo_s += t.stop();
        if built.is_ok() {
            report.neighbors_s += self.build_lists();
        }
        // The owned particles back to now; the ghosts stay at their reference until refreshed.
        let r = &mut self.verlet.reference;
        self.p.pos[..n].swap_with_slice(&mut r.pos);
        self.p.body[..n].swap_with_slice(&mut r.body);
        Ok(built?)
    }

    /// Where the lists are used at moved positions (r*, r^(n+1)): if some owned fluid particle is now
    /// more than half the skin from its reference (body frame, `pose` the tank's pose now), rebuilds the
    /// lists alone on the current ghost layer (whose positions must be current) and makes the next step
    /// rebuild in full. Collective.
    pub(super) fn check_lists(&mut self, domain: &Domain, pose: &Pose, report: &mut StepReport) {
        let worst = displacement(&self.p, &self.verlet.reference.body, pose);
        if domain.max_f64(worst) > 0.5 * self.params.skin {
            report.neighbors_s += self.build_lists();
            let n = self.p.n_owned;
            let r = &mut self.verlet.reference;
            r.pos.clear();
            r.pos.extend_from_slice(&self.p.pos[..n]);
            r.body.clear();
            r.body.extend((0..n).map(|i| pose.to_body(&self.p.pos[i])));
            self.verlet.pending = true;
            self.verlet.list_rebuilds += 1;
            report.rebuilt_lists = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One fluid particle at `body` (world position and velocity given) and one wall particle far away
    /// that moved with the tank, against a reference at the body-frame origin.
    fn two(pose: &Pose, body: Vec3, vel: Vec3) -> (Particles, Vec<Vec3>) {
        let mut p = Particles::default();
        p.push(body, pose.to_world(&body), vel, Kind::Fluid, 0);
        let wall = Vec3::new(1.0, 0.0, 0.0);
        p.push(
            wall,
            pose.to_world(&wall),
            pose.rigid_velocity(&wall),
            Kind::Wall,
            1,
        );
        p.n_owned = 2;
        (p, vec![Vec3::zeros(), wall])
    }

    /// The rebuild threshold: with the cases' skin 0.2 l0 (l0 = 4 mm), a fluid particle 0.099 l0 from its
    /// reference and at rest keeps the lists, one at 0.101 l0 rebuilds them; its velocity adds the
    /// coming move dt |u| (here 0.01 l0) to the prediction.
    #[test]
    fn half_the_skin_is_the_threshold() {
        let (l0, dt) = (0.004, 2e-4);
        let half_skin = 0.5 * 0.2 * l0;
        let pose = Pose::new(0.0, 0.0, Vec3::zeros());
        for (moved, speed, due) in [(0.099, 0.0, false), (0.101, 0.0, true), (0.095, 0.2, true)] {
            let (p, reference) = two(
                &pose,
                Vec3::new(moved * l0, 0.0, 0.0),
                Vec3::new(speed, 0.0, 0.0),
            );
            let d = predicted_displacement(&p, &reference, &pose, dt, 0.0);
            assert_eq!(
                d > half_skin,
                due,
                "moved {moved} l0 at {speed} m/s: {d:.3e} m"
            );
        }
    }

    /// The displacement is measured in the tank's frame: the wall particle, carried 0.5 m around the
    /// axis by a roll of 1 rad, has not moved; fluid rolling with the tank has not moved either, and fluid
    /// left behind in the world has moved by the roll (about 0.2 m at 0.2 m from the axis).
    #[test]
    fn displacement_is_measured_in_the_tank_frame() {
        let pose = Pose::new(1.0, 0.5, Vec3::zeros());
        let (mut p, reference) = two(&pose, Vec3::zeros(), Vec3::zeros());
        assert_eq!(displacement(&p, &reference, &pose), 0.0);
        // Rolling with the tank at 0.2 m from the axis: the rigid velocity, relative velocity zero.
        let body = Vec3::new(0.2, 0.0, 0.0);
        let reference = vec![body, reference[1]];
        p.body[0] = body;
        p.pos[0] = pose.to_world(&body);
        p.vel[0] = pose.rigid_velocity(&p.pos[0]);
        assert!(displacement(&p, &reference, &pose) < 1e-15);
        assert!(predicted_displacement(&p, &reference, &pose, 1e-3, 0.0) < 1e-15);
        // Left where the reference was in the world (the roll carried the reference away): 2 sin(1/2) x 0.2 m.
        p.pos[0] = body;
        let d = displacement(&p, &reference, &pose);
        assert!((d - 0.4 * 0.5f64.sin()).abs() < 1e-12, "{d}");
    }
}
