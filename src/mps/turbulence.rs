//! The sub-particle-scale (SPS) turbulence model (Gotoh, Shibahara & Sakai 2001; Gotoh & Sakai 2006;
//! docs/method.md, "Sub-particle-scale turbulence"): a Smagorinsky eddy viscosity
//! nu_t = (Cs l0)^2 |S|, |S| = sqrt(2 S:S), with S the symmetric part of the particle velocity
//! gradient at r^n, added to the molecular viscosity of the corrector's viscous term (taken at r*).
//!
//! The viscous term takes one viscosity per pair, nu_ij = nu + (nu_t,i + nu_t,j) / 2, so the force of
//! j on i is minus the force of i on j and the fluid's momentum is kept pair by pair. It is the
//! Laplacian form of div(nu_eff grad u): the term grad(nu_t) . (grad u)^T of the full stress is left
//! out, as in the MPS forms of the model.
//!
//! The CFL step bounds the eddy viscosity's own step limit: |S| is at most a few relative speeds over a
//! spacing, so nu_t dt / l0^2 <= Cs^2 |S| cfl l0 / v_max is of order cfl Cs^2, far below 1/4.

use crate::base::geometry::Vec3;
use crate::mps::operators::{laplacian_sum_weighted, NearPairs};
use crate::mps::step::{Fluid, StepError};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;
use nalgebra::Matrix3;

/// <grad u>_i = D/n0 sum_j (u_j - u_i) (r_j - r_i)^T / r_ij^2 W(r_ij) over the candidates `nbrs`
/// within `re` (the MPS gradient, docs/method.md "Gradient", applied to each velocity component);
/// `d_over_n0` is D/n0. Row a, column b: d u_a / d x_b.
pub fn velocity_gradient(
    pos: &[Vec3],
    vel: &[Vec3],
    i: usize,
    nbrs: &[u32],
    re: f64,
    d_over_n0: f64,
    pairs: &mut NearPairs,
) -> Matrix3<f64> {
    let (pi, ui) = (pos[i], vel[i]);
    pairs.gather(pos, &pi, nbrs, re);
    pairs.set_w_over_r2();
    let mut g = Matrix3::zeros();
    for (&j, &q) in pairs.j().iter().zip(pairs.quotient()) {
        if q > 0.0 {
            let j = j as usize;
            g += (vel[j] - ui) * (pos[j] - pi).transpose() * q;
        }
    }
    g * d_over_n0
}

/// |S| = sqrt(2 S:S) with S = (G + G^T) / 2, 1/s.
pub fn strain_rate(g: &Matrix3<f64>) -> f64 {
    let s = (g + g.transpose()) * 0.5;
    (2.0 * s.norm_squared()).sqrt()
}

/// The pair viscosity nu_ij = nu + (nu_t,i + nu_t,j) / 2 for a fluid j and nu + nu_t,i for a boundary
/// j (the wall moves rigidly and carries no eddy viscosity of its own), as a function of j.
pub fn pair_viscosity<'a>(
    kind: &'a [Kind],
    nu_t: &'a [f64],
    nu: f64,
    i: usize,
) -> impl Fn(usize) -> f64 + 'a {
    move |j| {
        let nu_j = if kind[j] == Kind::Fluid {
            nu_t[j]
        } else {
            nu_t[i]
        };
        nu + 0.5 * (nu_t[i] + nu_j)
    }
}

/// sum_j nu_ij (u_j - u_i) W(r_ij) over the candidates `nbrs` within `re`, with the
/// [`pair_viscosity`]. Times 2D/(n0 lambda0) it is the viscous acceleration. `pairs` is scratch space.
#[allow(clippy::too_many_arguments)]
pub fn eddy_laplacian_sum(
    pos: &[Vec3],
    vel: &[Vec3],
    kind: &[Kind],
    nu_t: &[f64],
    nu: f64,
    i: usize,
    nbrs: &[u32],
    re: f64,
    pairs: &mut NearPairs,
) -> Vec3 {
    laplacian_sum_weighted(
        pos,
        vel,
        i,
        nbrs,
        re,
        pairs,
        pair_viscosity(kind, nu_t, nu, i),
    )
}

impl Fluid<'_> {
    /// The SPS eddy viscosity nu_t,i = (Cs l0)^2 |S_i| of each owned fluid particle at r^n, from the
    /// velocity gradient over the Laplacian radius (boundary neighbours at their rigid velocity, so the
    /// walls' shear counts), then on the ghosts. Zero everywhere without the model. Collective.
    pub(super) fn eddy_viscosity(&mut self, domain: &Domain) -> Result<(), StepError> {
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        self.nu_t.clear();
        self.nu_t.resize(n_local, 0.0);
        let Some(cs) = self.params.sps_cs else {
            return Ok(());
        };
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let scale = (cs * self.params.l0).powi(2);
        let d_over_n0 = self.params.dim as f64 / self.lap.n0;
        let mut pairs = NearPairs::default();
        for i in 0..n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let (pos, vel) = (&self.p.pos, &self.p.vel);
            let g = velocity_gradient(
                pos,
                vel,
                i,
                self.nbrs.of(i),
                self.lap.re,
                d_over_n0,
                &mut pairs,
            );
            self.nu_t[i] = scale * strain_rate(&g);
        }
        t_ops.stop();
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.update_ghosts_f64(&mut self.nu_t, n_owned)?;
        t.stop();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mps::operators::LatticeConstants;

    /// A full 2D or 3D lattice of spacing l0 around particle 0, with velocity u = A r.
    fn lattice(dim: usize, l0: f64, a: &Matrix3<f64>) -> (Vec<Vec3>, Vec<Vec3>, Vec<u32>) {
        let k = 4;
        let kz = if dim == 3 { k } else { 0 };
        let mut pos = vec![Vec3::zeros()];
        for x in -k..=k {
            for y in -k..=k {
                for z in -kz..=kz {
                    if (x, y, z) != (0, 0, 0) {
                        pos.push(Vec3::new(x as f64, y as f64, z as f64) * l0);
                    }
                }
            }
        }
        let vel = pos.iter().map(|r| a * r).collect();
        let nbrs = (1..pos.len() as u32).collect();
        (pos, vel, nbrs)
    }

    /// On a full lattice the MPS gradient of a linear field is exact (sum r r^T W / r^2 = n0/D I), so a
    /// simple shear u = (gamma y, 0, 0) gives |S| = gamma, and a rigid rotation gives |S| = 0.
    #[test]
    fn strain_rate_of_a_shear_and_of_a_rotation() {
        let l0 = 0.004;
        for dim in [2, 3] {
            let lc = LatticeConstants::new(dim, l0, 3.1);
            let d_over_n0 = dim as f64 / lc.n0;
            let mut pairs = NearPairs::default();
            let gamma = 7.0;
            let shear = Matrix3::new(0.0, gamma, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            let (pos, vel, nbrs) = lattice(dim, l0, &shear);
            let g = velocity_gradient(&pos, &vel, 0, &nbrs, lc.re, d_over_n0, &mut pairs);
            assert!(
                (strain_rate(&g) - gamma).abs() < 1e-9 * gamma,
                "dim {dim}: |S| = {} for a shear of {gamma}",
                strain_rate(&g)
            );
            let spin = Matrix3::new(0.0, -gamma, 0.0, gamma, 0.0, 0.0, 0.0, 0.0, 0.0);
            let (pos, vel, nbrs) = lattice(dim, l0, &spin);
            let g = velocity_gradient(&pos, &vel, 0, &nbrs, lc.re, d_over_n0, &mut pairs);
            assert!(
                strain_rate(&g) < 1e-9 * gamma,
                "dim {dim}: rotation strains"
            );
        }
    }

    /// The pair viscosity is symmetric: for two fluid particles with different nu_t the viscous forces
    /// they exert on each other are equal and opposite.
    #[test]
    fn the_pair_viscosity_conserves_momentum() {
        let pos = vec![Vec3::zeros(), Vec3::new(0.003, 0.001, 0.0)];
        let vel = vec![Vec3::new(0.1, 0.0, 0.0), Vec3::new(-0.2, 0.05, 0.0)];
        let kind = vec![Kind::Fluid, Kind::Fluid];
        let nu_t = vec![2e-5, 7e-6];
        let mut pairs = NearPairs::default();
        let f01 = eddy_laplacian_sum(&pos, &vel, &kind, &nu_t, 1e-6, 0, &[1], 0.0124, &mut pairs);
        let f10 = eddy_laplacian_sum(&pos, &vel, &kind, &nu_t, 1e-6, 1, &[0], 0.0124, &mut pairs);
        assert!(f01.norm() > 0.0);
        assert!((f01 + f10).norm() < 1e-15 * f01.norm());
    }

    /// With nu_t = 0 the sum is the molecular viscosity times the plain Laplacian sum, to the bit.
    #[test]
    fn without_eddy_viscosity_it_is_the_laplacian() {
        let l0 = 0.004;
        let a = Matrix3::new(1.0, 2.0, 0.0, -3.0, 0.5, 0.0, 0.0, 0.0, 0.0);
        let (pos, mut vel, nbrs) = lattice(2, l0, &a);
        for (k, v) in vel.iter_mut().enumerate() {
            v.x += (k as f64 * 0.37).sin() * 0.01;
        }
        let kind = vec![Kind::Fluid; pos.len()];
        let nu_t = vec![0.0; pos.len()];
        let mut pairs = NearPairs::default();
        let re = 3.1 * l0;
        let s = eddy_laplacian_sum(&pos, &vel, &kind, &nu_t, 1.0, 0, &nbrs, re, &mut pairs);
        let plain = crate::mps::operators::laplacian_sum(&pos, &vel, 0, &nbrs, re, &mut pairs);
        assert_eq!(s, plain);
    }
}
