//! The corrector of docs/method.md ("Step"): u^(n+1) = u* + dt (nu <lap u*> - <grad P^(n+1)> / rho),
//! r^(n+1) = r* + dt (u^(n+1) - u*), then particle shifting if on; and the pressures the walls show the
//! fluid: the extrapolated wall pressure and the fluid's moment on the walls.

use crate::base::geometry::{Pose, Vec3};
use crate::config::case::GradientModel;
use crate::mps::gradient::{blended_gradient, gradient, surface_gradient, surface_share};
use crate::mps::operators::{kernel_of_r2, laplacian_sum_listed, NearPairs};
use crate::mps::ppe_rows::{PpeRole, DRY_WALL};
use crate::mps::step::{Fluid, StepReport};
use crate::mps::turbulence::pair_viscosity;
use crate::particles::Kind;
use crate::solver::stages::Timed;

/// What cuts a particle's support, for `corrected_interior`: the free surface before a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Near {
    /// With the distance to the nearest surface particle, m.
    Surface(f64),
    Wall,
    Neither,
}

impl Fluid<'_> {
    /// For each owned fluid particle, with every operator evaluated at r* (the velocities are stored
    /// first, the positions move after): u^(n+1)_i = u*_i + dt (<nu lap u*>_i - <grad P>_i / rho),
    /// <grad P>_i = D/n0 sum_j (P_j - P_min,i)/r_ij^2 (r_j - r_i) W(r_ij) (Koshizuka, the default) or
    /// (P_j + P_i) in place of (P_j - P_min,i) (docs/method.md, "Pressure gradient"), or a corrected form
    /// (docs/method.md, "Corrected gradient"), and the viscous term of [`Fluid::viscous_acceleration`];
    /// then r^(n+1)_i = r*_i + dt (u^(n+1)_i - u*_i).
    pub(super) fn correct(&mut self, dt: f64, report: &mut StepReport) {
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let n_owned = self.p.n_owned;
        let prm = &self.params;
        let d_over_n0 = prm.dim as f64 / self.nd.n0;
        let rho = prm.density;
        let mut pairs = NearPairs::default();
        let (mut fj, mut fw) = (Vec::<u32>::new(), Vec::<f64>::new());
        for i in 0..n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let (mut js, mut ws) = self.near.of(i);
            // With `dry_walls = "air"` the walls above the water are air to the gradient: no pair.
            let code = &self.ppe_index;
            if prm.dry_walls_air && js.iter().any(|&j| code[j as usize] == DRY_WALL) {
                fj.clear();
                fw.clear();
                for (&j, &w) in js.iter().zip(ws) {
                    if code[j as usize] != DRY_WALL {
                        fj.push(j);
                        fw.push(w);
                    }
                }
                (js, ws) = (&fj[..], &fw[..]);
            }
            let (pos, pressure) = (&self.p.pos, &self.p.pressure);
            let grad = match prm.gradient {
                GradientModel::CorrectedInterior => match self.near_boundary(i, js) {
                    Near::Wall if prm.wall_pmin_fraction < 1.0 => {
                        let theta = prm.wall_pmin_fraction;
                        blended_gradient(pos, pressure, i, js, ws, theta, d_over_n0)
                    }
                    Near::Surface(d) => {
                        let kind = &self.p.kind;
                        let is_fluid = |j: usize| kind[j] == Kind::Fluid;
                        let theta = prm.surface_pmin_fraction * self.surface_ramp(d);
                        surface_gradient(pos, pressure, is_fluid, i, js, ws, theta, d_over_n0)
                    }
                    near => {
                        let model = prm.gradient.at(near != Near::Neither);
                        gradient(pos, pressure, i, js, ws, model, d_over_n0)
                    }
                },
                m => gradient(pos, pressure, i, js, ws, m, d_over_n0),
            };
            let visc = self.viscous_acceleration(i, &mut pairs);
            self.u_new[i] = self.ustar[i] + (visc - grad / rho) * dt;
        }
        for i in 0..n_owned {
            if self.p.kind[i] == Kind::Fluid {
                let unew = self.u_new[i];
                self.p.pos[i] += (unew - self.ustar[i]) * dt;
                self.p.vel[i] = unew;
            }
        }
        report.operators_s += t_ops.stop();
    }

    /// The viscous acceleration of fluid particle i at r*, from u*:
    /// <nu lap u>_i = 2D/(n0 lambda0) sum_j nu_ij (u_j - u_i) W(r_ij) over the Laplacian radius
    /// (docs/method.md, "Laplacian"), with nu_ij = nu, or the SPS pair viscosity of
    /// crate::mps::turbulence. The walls' rigid velocities are in the sum (no slip). With one radius
    /// for number density and Laplacian the pairs are those the number density kept, weights included;
    /// otherwise they are found again at re_L (`pairs` is scratch space). Zero when nu = 0 and no SPS.
    fn viscous_acceleration(&self, i: usize, pairs: &mut NearPairs) -> Vec3 {
        let prm = &self.params;
        if prm.viscosity == 0.0 && prm.sps_cs.is_none() {
            return Vec3::zeros();
        }
        let (js, ws) = if self.lap.re == self.nd.re {
            self.near.of(i)
        } else {
            pairs.gather(&self.p.pos, &self.p.pos[i], self.nbrs.of(i), self.lap.re);
            (pairs.j(), pairs.w())
        };
        let lapf = self.lap.laplacian_factor(prm.dim);
        let vel = &self.p.vel;
        match prm.sps_cs {
            Some(_) => {
                let nu_ij = pair_viscosity(&self.p.kind, &self.nu_t, prm.viscosity, i);
                laplacian_sum_listed(vel, i, js, ws, nu_ij) * lapf
            }
            None => laplacian_sum_listed(vel, i, js, ws, |_| 1.0) * (prm.viscosity * lapf),
        }
    }

    /// The share of the surface branch's P_min repulsion at a distance `d` from the nearest surface
    /// particle: 1, or with `surface_pmin_ramp` = a l0 falling linearly from 1 at a l0 to 0 at re, so
    /// that a particle crossing into the branch's reach meets no step in its force (docs/stability.md
    /// section 16).
    fn surface_ramp(&self, d: f64) -> f64 {
        surface_share(d, self.nd.re, self.params.surface_pmin_ramp)
    }

    /// Whether i or one of its neighbours `js` is a free-surface (Dirichlet) fluid particle (i's
    /// support is then cut by the surface), with the distance to the nearest one, else a wall (whose
    /// pressure is extrapolated rather than solved). Reads the PPE roles, which hold the ghosts' too.
    fn near_boundary(&self, i: usize, js: &[u32]) -> Near {
        let mut near = Near::Neither;
        let mut d2 = f64::INFINITY;
        for k in std::iter::once(i).chain(js.iter().map(|&j| j as usize)) {
            if self.p.kind[k] != Kind::Fluid {
                if d2 == f64::INFINITY {
                    near = Near::Wall;
                }
            } else if PpeRole::of(self.ppe_index[k]) == PpeRole::Dirichlet {
                d2 = d2.min((self.p.pos[k] - self.p.pos[i]).norm_squared());
            }
        }
        if d2 < f64::INFINITY {
            return Near::Surface(d2.sqrt());
        }
        near
    }

    /// Particle shifting (when `shifting` > 0): each interior fluid particle moves by shifting l0 F_i,
    /// capped at 0.05 l0, down the number-density gradient, which keeps the distribution near a lattice
    /// and damps pressure noise.
    pub(super) fn shift(&mut self) {
        let prm = &self.params;
        if prm.shifting > 0.0 {
            let cap = 0.05 * prm.l0;
            for i in 0..self.p.n_owned {
                if self.p.kind[i] == Kind::Fluid && !self.surface[i] {
                    let mut dr = self.asymmetry[i] * (prm.shifting * prm.l0);
                    let m = dr.norm();
                    if m > cap {
                        dr *= cap / m;
                    }
                    self.p.pos[i] += dr;
                }
            }
        }
    }

    /// Moment about the roll axis of the fluid's pressure on the wetted inner walls (docs/method.md "Fluid moment"):
    /// Q = sum_faces (s - c) x (-P(s) dA n), over the wall particles of the first layer, with s the point of
    /// the inner wall surface facing the particle, n the inward normal, dA = l0^(D-1) (times the breadth in
    /// 2D) and P(s) interpolated from the fluid with the hydrostatic correction, over every fluid particle
    /// within the Laplacian radius of s (the first-layer walls' own fluid lists, which reach l0/2 further
    /// than the others). Evaluated at r*, where the pressure was solved.
    pub(super) fn wall_moment(&self, pose: &Pose) -> f64 {
        let l0 = self.params.l0;
        let area = if self.params.dim == 3 {
            l0 * l0
        } else {
            l0 * self.params.volume / (l0 * l0)
        };
        let c = pose.center;
        let mut q = 0.0;
        let mut pairs = NearPairs::default();
        for i in 0..self.p.n_owned {
            if self.p.kind[i] != Kind::Wall || !self.active_wall[i] {
                continue;
            }
            let Some(n_body) = self.tank.face_normal(&self.p.body[i], l0) else {
                continue;
            };
            let s = pose.to_world(&(self.p.body[i] + n_body * (0.5 * l0)));
            let Some(p) = self.fluid_pressure_at(self.face_nbrs.of(i), &s, &mut pairs) else {
                continue;
            };
            let f = pose.vector_to_world(&n_body) * (-p * area);
            let arm = s - c;
            q += arm.x * f.y - arm.y * f.x;
        }
        q
    }

    /// Wall pressure from the fluid next to it with the hydrostatic correction (a Neumann condition
    /// dP/dn = rho g . n): P_w = sum_j W (P_j + rho g (y_j - y_w)) / sum_j W over fluid j.
    /// With `wall_mirror` the weights are centred on the wall particle's mirror point across the wall
    /// surface instead, over a radius of 1.5 l0 ([`Fluid::mirror_pressure`]).
    pub(super) fn extrapolate_wall_pressure(&mut self, n_owned: usize) {
        let mut pairs = NearPairs::default();
        for i in 0..n_owned {
            if self.p.kind[i] == Kind::Wall && self.active_wall[i] {
                let at = self.p.pos[i];
                let mirrored = if self.params.wall_mirror {
                    self.mirror_pressure(i)
                } else {
                    None
                };
                self.p.pressure[i] = mirrored
                    .or_else(|| self.fluid_pressure_at(self.nbrs.of(i), &at, &mut pairs))
                    .unwrap_or(0.0);
            }
        }
    }

    /// Mirror-point wall pressure (docs/stability.md, cure 3a): with r_m the mirror of wall particle w
    /// across the inner wall surface (body frame, each axis the particle lies outside of),
    /// P_w = sum_j W(|r_j - r_m|, 1.5 l0) (P_j + rho g (y_j - y_w)) / sum_j W over fluid j, clamped at 0.
    /// Near the mirror point the weight of the fluid particle there dominates (W(0) = 5.7, W(l0) = 0.4),
    /// so a wall column takes the pressure of the fluid at its own depth, row by row, and the end-wall
    /// particles beside the contact line see the fluid's own near-surface profile. None when no fluid
    /// of w's list lies within 1.5 l0 of r_m (the deeper layers, whose mirror points lie beyond the list:
    /// they keep the plain extrapolation). Only fluid within the Laplacian radius of w counts: w's list
    /// holds every pair within that radius, and beyond it some pairs or others depending on where the
    /// particles were when it was built, so without the test the sum would depend on when that was.
    fn mirror_pressure(&self, i: usize) -> Option<f64> {
        let pose = self.pose?;
        let mut mirror = self.p.body[i];
        let mut unused = Vec3::zeros();
        if !self.tank.reflect_inside(&mut mirror, &mut unused, 1.0) {
            return None;
        }
        let rm = pose.to_world(&mirror);
        let radius = 1.5 * self.params.l0;
        let (rw, re2) = (self.p.pos[i], self.lap.re * self.lap.re);
        let body_force = self.body_force_at(&rw);
        let (mut num, mut den) = (0.0, 0.0);
        for &j in self.nbrs.of(i) {
            let j = j as usize;
            if self.p.kind[j] != Kind::Fluid || (self.p.pos[j] - rw).norm_squared() >= re2 {
                continue;
            }
            let w = kernel_of_r2((self.p.pos[j] - rm).norm_squared(), radius);
            num += w * (self.p.pressure[j] + body_force.dot(&(rw - self.p.pos[j])));
            den += w;
        }
        (den > 0.0).then(|| (num / den).max(0.0))
    }

    /// rho (g - a_w) at a wall point: the pressure gradient of fluid at rest relative to the tank there,
    /// with a_w the tank's rigid acceleration when `wall_accelerating`, else 0 (docs/method.md,
    /// "Wall pressure").
    pub(super) fn body_force_at(&self, at: &Vec3) -> Vec3 {
        let prm = &self.params;
        let mut g = Vec3::new(0.0, -prm.gravity, 0.0);
        if prm.wall_accelerating {
            if let Some(pose) = &self.pose {
                g -= pose.rigid_acceleration(at, self.roll_accel);
            }
        }
        g * prm.density
    }

    /// Pressure at point `at` from the fluid among `js` with the Neumann correction:
    /// sum_j W(|r_j - at|) (P_j + rho (g - a_w) . (r_at - r_j)) / sum_j W, clamped at zero (with a_w = 0,
    /// P_j + rho g (y_j - y_at)); None without fluid nearby.
    /// `js` must hold every fluid particle within the Laplacian radius of `at`.
    fn fluid_pressure_at(&self, js: &[u32], at: &Vec3, pairs: &mut NearPairs) -> Option<f64> {
        let body_force = self.body_force_at(at);
        let (mut num, mut den) = (0.0, 0.0);
        // The pairs beyond the radius (W = 0) add nothing to either sum.
        pairs.gather(&self.p.pos, at, js, self.lap.re);
        for (&j, &w) in pairs.j().iter().zip(pairs.w()) {
            let j = j as usize;
            if self.p.kind[j] != Kind::Fluid {
                continue;
            }
            num += w * (self.p.pressure[j] + body_force.dot(&(at - self.p.pos[j])));
            den += w;
        }
        (den > 0.0).then(|| (num / den).max(0.0))
    }
}
