//! Collisions and guards at r^(n+1): the inelastic collision model, the no-penetration guard of the
//! walls, and the per-particle checks (finite values, inside the tank, Courant number) whose failure
//! stops the run.

use crate::base::geometry::{Pose, Vec3};
use crate::mps::fault;
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;

/// Restitution of the collision model and of the wall guard.
/// The largest distance a particle may move in one step, in spacings: beyond it the step is too
/// long for the particle's speed (the pairs it meets were not in its lists' reach).
pub const MAX_COURANT: f64 = 0.5;

const RESTITUTION: f64 = 0.2;

impl Fluid<'_> {
    /// When `collision_distance` > 0: the ghosts at r^(n+1) (collisions need them there, not at r*),
    /// then [`Fluid::collide`].
    pub(super) fn collisions(
        &mut self,
        domain: &Domain,
        dt: f64,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        if self.params.collision_distance > 0.0 {
            let n_owned = self.p.n_owned;
            let t = Timed::start(&self.stages, |s| s.halo);
            domain.update_ghosts_vec3(&mut self.p.pos, n_owned)?;
            domain.update_ghosts_vec3(&mut self.p.vel, n_owned)?;
            report.halo_s += t.stop();
            self.collide(n_owned, dt);
        }
        Ok(())
    }

    /// Inelastic collisions between particles closer than `collision_distance` that still approach each
    /// other (Koshizuka's collision model): the approach velocity along the pair is reversed with
    /// restitution e = 0.2, du_i = -(1 + e) s ((u_i - u_j) . n) n with s = 1/2 (a boundary particle acts
    /// as an infinite mass: s = 1), and r_i += dt du_i. It keeps particles from interpenetrating where the
    /// pressure gradient alone under-resolves the repulsion (contact lines, jets).
    fn collide(&mut self, n_owned: usize, dt: f64) {
        let rc = self.params.collision_distance;
        // The velocities before any collision, in a buffer kept across steps.
        self.u_collide.clear();
        self.u_collide.extend_from_slice(&self.p.vel);
        let before = &self.u_collide;
        for i in 0..n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let pi = self.p.pos[i];
            let mut du = Vec3::zeros();
            // Candidates from the number-density pairs at r*: rc is well inside that radius.
            for &j in self.near.of(i).0 {
                let j = j as usize;
                let rij = self.p.pos[j] - pi;
                let r2 = rij.norm_squared();
                if r2 >= rc * rc || r2 == 0.0 {
                    continue;
                }
                let r = r2.sqrt();
                let n = rij / r;
                let approach = (before[i] - before[j]).dot(&n);
                if approach <= 0.0 {
                    continue;
                }
                let share = if self.p.kind[j] == Kind::Fluid {
                    0.5
                } else {
                    1.0
                };
                du -= n * ((1.0 + RESTITUTION) * share * approach);
            }
            self.p.vel[i] += du;
        }
        // Positions move after the pass, so the outcome does not depend on the particle order or on
        // which rank holds a neighbour (np = 1 and np = 2 agree to round-off).
        for (i, u0) in before.iter().enumerate().take(n_owned) {
            if self.p.kind[i] == Kind::Fluid {
                self.p.pos[i] += (self.p.vel[i] - u0) * dt;
            }
        }
    }

    /// No-penetration guard: a fluid particle the pressure and collisions let past a wall surface is
    /// mirrored back and its outward velocity relative to the wall reversed (restitution 0.2). Sets the
    /// body-frame positions (the slabs are cut in the body frame). Returns how many were mirrored.
    pub(super) fn wall_guard(&mut self, pose: &Pose) -> u64 {
        let mut guarded = 0;
        for i in 0..self.p.n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let mut body = pose.to_body(&self.p.pos[i]);
            if self.tank.is_outside(&body, 0.0) {
                let vw = pose.rigid_velocity(&self.p.pos[i]);
                let mut v_rel = pose.vector_to_body(&(self.p.vel[i] - vw));
                self.tank.reflect_inside(&mut body, &mut v_rel, RESTITUTION);
                self.p.pos[i] = pose.to_world(&body);
                self.p.vel[i] = pose.rigid_velocity(&self.p.pos[i]) + pose.vector_to_world(&v_rel);
                guarded += 1;
            }
            self.p.body[i] = body;
        }
        guarded
    }

    /// With [`Fluid::reject_crossings`], a step in which the guard mirrored a fluid particle back
    /// across a wall (`guarded` of them here) is [`StepError::TooFast`]: with mirror walls nothing
    /// but a step too long for the particle's approach lets it cross, and a shorter one may not.
    /// Collective.
    pub(super) fn reject_crossing(
        &self,
        domain: &Domain,
        guarded: u64,
        dt: f64,
    ) -> Result<(), StepError> {
        if !self.reject_crossings {
            return Ok(());
        }
        let crossed = (guarded > 0)
            .then(|| format!("{guarded} fluid particle(s) crossed a wall in a step of {dt:.3e} s"));
        match fault::agree_message(domain, crossed) {
            Some((rank, message)) => Err(StepError::TooFast { rank, message }),
            None => Ok(()),
        }
    }

    /// The checks of every owned fluid particle ([`Fluid::check_particle`]). Errors are agreed
    /// collectively, so no rank is left waiting in a collective; the first failing rank's diagnostic goes
    /// to every rank. A Courant violation is tested first and is [`StepError::TooFast`]: the step, not
    /// the state, was wrong, and a smaller one may pass, even where the fast particle also left the
    /// tank. Then the hard faults (a non-finite value, a slow particle outside the tank). Collective.
    pub(super) fn check_particles(
        &self,
        domain: &Domain,
        pose: &Pose,
        dt: f64,
        step: u64,
        time: f64,
    ) -> Result<(), StepError> {
        let fluid = || (0..self.p.n_owned).filter(|&i| self.p.kind[i] == Kind::Fluid);
        // A particle too fast for the step is the step's failure, whatever else it did (a particle
        // thrown through a wall by one step's pressure is one): the step is retried shorter.
        let fast = fluid().find_map(|i| self.check_courant(i, dt, step, time));
        if let Some((rank, message)) = fault::agree_message(domain, fast.map(|e| e.to_string())) {
            return Err(StepError::TooFast { rank, message });
        }
        let hard = fluid().find_map(|i| self.check_particle(i, pose, step, time));
        match fault::agree_message(domain, hard.map(|e| e.to_string())) {
            Some((rank, message)) => Err(StepError::Agreed { rank, message }),
            None => Ok(()),
        }
    }

    /// The Courant check of fluid particle i: |u| dt / l0 above [`MAX_COURANT`].
    fn check_courant(&self, i: usize, dt: f64, step: u64, time: f64) -> Option<StepError> {
        let (pos, vel) = (self.p.pos[i], self.p.vel[i]);
        let courant = vel.norm() * dt / self.params.l0;
        (courant > MAX_COURANT).then(|| StepError::Courant {
            id: self.p.id[i],
            x: pos.x,
            y: pos.y,
            z: pos.z,
            courant,
            speed: vel.norm(),
            dt,
            step,
            time,
        })
    }

    /// A fluid particle's hard failure, if any: a non-finite position, velocity or pressure; a position
    /// past the wall and dummy layers.
    fn check_particle(&self, i: usize, pose: &Pose, step: u64, time: f64) -> Option<StepError> {
        let (pos, vel, id) = (self.p.pos[i], self.p.vel[i], self.p.id[i]);
        let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
        // The body position was last set from a finite world position (or at the start).
        let last = if finite(&pos) {
            pos
        } else {
            pose.to_world(&self.p.body[i])
        };
        let not_finite = |field| StepError::NotFinite {
            field,
            id,
            x: last.x,
            y: last.y,
            z: last.z,
            step,
            time,
        };
        if !finite(&pos) {
            return Some(not_finite("position"));
        }
        if !finite(&vel) {
            return Some(not_finite("velocity"));
        }
        if !self.p.pressure[i].is_finite() {
            return Some(not_finite("pressure"));
        }
        let body = pose.to_body(&pos);
        let through = (self.layers.wall + self.layers.dummy) as f64 * self.params.l0;
        if self.tank.is_outside(&body, through) {
            return Some(StepError::Escaped {
                id,
                x: body.x,
                y: body.y,
                z: body.z,
                step,
                time,
            });
        }
        None
    }
}
