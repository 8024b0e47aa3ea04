//! The predictor of docs/method.md ("Step"), the explicit half of the step:
//! u* = u^n + dt (nu <lap u^n> + g) (with the SPS model, the pairwise eddy viscosity of
//! crate::mps::turbulence in place of nu), then r* = r^n + dt u*, with the walls moved rigidly to the new pose.

use crate::base::geometry::{Pose, Vec3};
use crate::mps::operators::{laplacian_sum, NearPairs};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::mps::turbulence::eddy_laplacian_sum;
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;

impl Fluid<'_> {
    /// Viscosity and gravity at r^n, for each owned fluid particle:
    /// u*_i = u^n_i + dt (nu <lap u>_i + g), <lap u>_i = 2D/(n0 lambda0) sum_j (u_j - u_i) W(r_ij) over
    /// the Laplacian radius (docs/method.md, "Laplacian"). With the Stokes layers of the 2D side
    /// walls the update goes through their shear instead; the moment of that shear about the roll axis,
    /// which the tank reacts, is returned (N m).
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
        let gvec = Vec3::new(0.0, -prm.gravity, 0.0);
        self.ustar.clear();
        self.ustar.extend_from_slice(&self.p.vel);
        self.u_old.clear();
        self.u_old.extend_from_slice(&self.p.vel);
        self.u_new.clear();
        self.u_new.resize(n_local, Vec3::zeros());
        let lapf = self.lap.laplacian_factor(prm.dim);
        let mass = prm.mass();
        let mut q_side = 0.0;
        let mut pairs = NearPairs::default();
        for i in 0..n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let mut acc = gvec;
            let (pos, vel) = (&self.p.pos, &self.p.vel);
            if prm.sps_cs.is_some() {
                let (kind, nu_t) = (&self.p.kind, &self.nu_t);
                let nbrs = self.nbrs.of(i);
                let lu = eddy_laplacian_sum(
                    pos,
                    vel,
                    kind,
                    nu_t,
                    prm.viscosity,
                    i,
                    nbrs,
                    self.lap.re,
                    &mut pairs,
                );
                acc += lu * lapf;
            } else if prm.viscosity > 0.0 {
                let lu = laplacian_sum(pos, vel, i, self.nbrs.of(i), self.lap.re, &mut pairs);
                acc += lu * (prm.viscosity * lapf);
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
