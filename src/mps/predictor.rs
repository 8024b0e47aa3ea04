//! The predictor of docs/method.md ("Step"), the explicit half of the step: u* = u^n + dt g (with the
//! 2D side walls' shear), then r* = r^n + dt u*, with the walls moved rigidly to the new pose. The
//! viscous term is taken at r* with the pressure, in the corrector (crate::mps::corrector), over the
//! pairs the number density found there.

use crate::base::geometry::{Pose, Vec3};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;

impl Fluid<'_> {
    /// Gravity for each owned fluid particle: u*_i = u^n_i + dt g. With the Stokes layers of the 2D
    /// side walls the update goes through their shear instead; the moment of that shear about the roll
    /// axis, which the tank reacts, is returned (N m).
    pub(super) fn predict(
        &mut self,
        dt: f64,
        pose_old: &Pose,
        pose_new: &Pose,
        report: &mut StepReport,
    ) -> f64 {
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        let prm = &self.params;
        let acc = Vec3::new(0.0, -prm.gravity, 0.0);
        self.ustar.clear();
        self.ustar.extend_from_slice(&self.p.vel);
        self.u_old.clear();
        self.u_old.extend_from_slice(&self.p.vel);
        self.u_new.clear();
        self.u_new.resize(n_local, Vec3::zeros());
        let mass = prm.mass();
        let mut q_side = 0.0;
        for i in 0..n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let u0 = self.ustar[i];
            self.ustar[i] = match &prm.side_walls {
                None => u0 + acc * dt,
                Some(layers) => {
                    let r = self.p.pos[i];
                    let (w_old, w_new) = (pose_old.rigid_velocity(&r), pose_new.rigid_velocity(&r));
                    let u = layers.advance(u0, acc, w_old, w_new, dt);
                    let f = (u - u0) / dt - acc;
                    let arm = r - pose_new.center;
                    q_side -= mass * (arm.x * f.y - arm.y * f.x);
                    u
                }
            };
        }
        report.operators_s += t_ops.stop();
        q_side
    }

    /// r*_i = r^n_i + dt u*_i for the owned fluid; boundary particles to the new pose, r = c + R(phi)
    /// r_body with v = phi' e_axis x (r - c) (docs/method.md, "Walls"). Then the ghosts at r*, and the
    /// lists checked there ([`Fluid::check_lists`]).
    pub(super) fn advance_to_rstar(
        &mut self,
        domain: &mut Domain,
        dt: f64,
        pose_new: &Pose,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        for i in 0..n_local {
            if self.p.kind[i].is_boundary() {
                let w = pose_new.to_world(&self.p.body[i]);
                self.p.pos[i] = w;
                self.p.vel[i] = pose_new.rigid_velocity(&w);
            } else if i < n_owned {
                self.p.pos[i] += self.ustar[i] * dt;
                self.p.vel[i] = self.ustar[i];
            }
        }
        report.operators_s += t_ops.stop();
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.update_ghosts_vec3(&mut self.p.pos, n_owned)?;
        domain.update_ghosts_vec3(&mut self.p.vel, n_owned)?;
        report.halo_s += t.stop();
        self.check_lists(domain, pose_new, report);
        Ok(())
    }
}
