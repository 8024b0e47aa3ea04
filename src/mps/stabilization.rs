//! Dynamic stabilisation (Tsuruta et al. 2013), the close-pair repulsion that can replace the
//! inelastic collisions (docs/stability.md, "Cures measured"). At r^(n+1), for every pair closer than
//! l_DS = ds_alpha l0:
//!
//! ```text
//! du_DS,ij  = (l_DS - r_ij) / dt                       (the speed that restores l_DS in one step)
//! dP_DS,ij  = rho m_j/(m_i + m_j) du_DS,ij^2            (m_j/(m_i + m_j) = 1/2 between fluid particles,
//!                                                       1 against a wall or dummy: infinite mass)
//! grad P_DS,i = D/n0 sum_j dP_DS,ij / r_ij  e_ij W(r_ij)  (e_ij = (r_j - r_i)/r_ij)
//! u_i <- u_i - dt/rho grad P_DS,i;   r_i <- r_i - dt^2/rho grad P_DS,i
//! ```
//!
//! Each pair's term, (D/n0) dt dP_DS,ij W / (rho r_ij), is held to m_j/(m_i + m_j) du_DS,ij: for a pair
//! much closer than l_DS, W(r)/r would otherwise push it apart by more than the gap in one step (by
//! 2.6x at 0.1 l0 in 2D), with a speed that grows as 1/dt, so that no shorter retried step could pass.
//!
//! dP_DS,ij is symmetric and e_ij antisymmetric, so between fluid particles the pair's momentum is
//! conserved exactly. Every pair acts, approaching or not: it is a pressure that holds a minimum
//! spacing, not an impulse; it vanishes for r >= l_DS. All updates are computed before any particle
//! moves, so the outcome does not depend on the particle order or the partition.

use crate::base::geometry::Vec3;
use crate::mps::operators::{clearly_beyond, kernel};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;

/// The constants of the dynamic stabilisation: l_ds the restored spacing, re the kernel's radius,
/// d_over_n0 = D/n0, dt the step.
#[derive(Debug, Clone, Copy)]
pub struct DsConstants {
    pub l_ds: f64,
    pub re: f64,
    pub d_over_n0: f64,
    pub dt: f64,
}

/// The velocity change -dt/rho grad P_DS,i of fluid particle i from its candidate neighbours `js`
/// (module doc).
pub fn ds_velocity_change(
    pos: &[Vec3],
    kind: &[Kind],
    i: usize,
    js: &[u32],
    c: &DsConstants,
) -> Vec3 {
    let DsConstants {
        l_ds,
        re,
        d_over_n0,
        dt,
    } = *c;
    let pi = pos[i];
    let mut du = Vec3::zeros();
    for &j in js {
        let j = j as usize;
        let rij = pos[j] - pi;
        let r2 = rij.norm_squared();
        if clearly_beyond(r2, l_ds) {
            continue;
        }
        let r = r2.sqrt();
        if r >= l_ds || r == 0.0 {
            continue;
        }
        let share = if kind[j] == Kind::Fluid { 0.5 } else { 1.0 };
        let gap = (l_ds - r) / dt;
        // -dt/rho * (dP/r) e_ij W with dP = rho share gap^2.
        let mut m = dt * share * gap * gap * kernel(r, re) / (r * r);
        // Below about 0.28 l0 in 2D (0.12 l0 in 3D) W/r would move i by more than its share of the
        // gap, and the pair past l_DS: the pair's change is held to the speed that restores l_DS.
        if m * r * d_over_n0 > share * gap {
            m = share * gap / (r * d_over_n0);
        }
        du -= rij * m;
    }
    du * d_over_n0
}

impl Fluid<'_> {
    /// The dynamic stabilisation of the module doc on every owned fluid particle, in place of the
    /// collisions (`collision_model = "dynamic_stabilization"`): the ghosts at r^(n+1) first, and the lists
    /// checked there ([`Fluid::check_lists`]). Collective.
    pub(super) fn dynamic_stabilization(
        &mut self,
        domain: &Domain,
        dt: f64,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        let Some(l_ds) = self.params.ds_distance else {
            return Ok(());
        };
        let n_owned = self.p.n_owned;
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.update_ghosts_vec3(&mut self.p.pos, n_owned)?;
        report.halo_s += t.stop();
        if let Some(pose) = self.pose {
            self.check_lists(domain, &pose, report);
        }
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let c = DsConstants {
            l_ds,
            re: self.nd.re,
            d_over_n0: self.params.dim as f64 / self.nd.n0,
            dt,
        };
        let (pos, kind) = (&self.p.pos, &self.p.kind);
        let du: Vec<Vec3> = (0..n_owned)
            .map(|i| {
                if kind[i] == Kind::Fluid {
                    let js = self.nbrs.of(i);
                    ds_velocity_change(pos, kind, i, js, &c)
                } else {
                    Vec3::zeros()
                }
            })
            .collect();
        for (i, d) in du.into_iter().enumerate() {
            self.p.vel[i] += d;
            self.p.pos[i] += d * dt;
        }
        report.operators_s += t_ops.stop();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two fluid particles 0.5 l0 apart (l_DS = 0.8 l0): the changes are equal and opposite (momentum
    /// conserved to round-off) and push them apart; a particle farther than l_DS gets none; against a
    /// wall particle (infinite mass) the fluid particle takes twice the change.
    #[test]
    fn a_close_pair_is_pushed_apart_with_its_momentum_conserved() {
        let (l0, dt) = (0.01, 1e-3);
        let pos = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.5 * l0, 0.0, 0.0),
            Vec3::new(0.0, 5.0 * l0, 0.0),
            Vec3::new(0.0, 5.9 * l0, 0.0),
        ];
        let kind = vec![Kind::Fluid; 4];
        let c = DsConstants {
            l_ds: 0.8 * l0,
            re: 3.1 * l0,
            d_over_n0: 2.0 / 13.5132,
            dt,
        };
        let du0 = ds_velocity_change(&pos, &kind, 0, &[1], &c);
        let du1 = ds_velocity_change(&pos, &kind, 1, &[0], &c);
        assert!(du0.x < 0.0 && du1.x > 0.0, "{du0:?} {du1:?}");
        assert!((du0 + du1).norm() < 1e-12 * du0.norm(), "{du0:?} {du1:?}");
        let far = ds_velocity_change(&pos, &kind, 2, &[3], &c);
        assert_eq!(far, Vec3::zeros());
        let wall = vec![Kind::Fluid, Kind::Wall, Kind::Fluid, Kind::Fluid];
        let du_wall = ds_velocity_change(&pos, &wall, 0, &[1], &c);
        assert!((du_wall - du0 * 2.0).norm() < 1e-12 * du0.norm());
    }

    /// Two fluid particles 0.1 l0 apart are moved apart by at most the gap to l_DS in one step, at any
    /// dt (the kernel's W/r alone would push them 2.6x past it); at 0.5 l0 the hold does not act (the
    /// change equals the formula's).
    #[test]
    fn a_very_close_pair_is_not_pushed_past_l_ds() {
        let l0 = 0.008;
        let kind = vec![Kind::Fluid; 2];
        for dt in [2e-3, 2.5e-4] {
            let c = DsConstants {
                l_ds: 0.8 * l0,
                re: 3.1 * l0,
                d_over_n0: 2.0 / 13.5132,
                dt,
            };
            let pos = vec![Vec3::zeros(), Vec3::new(0.1 * l0, 0.0, 0.0)];
            let du: Vec<Vec3> = (0..2)
                .map(|i| ds_velocity_change(&pos, &kind, i, &[1 - i as u32], &c))
                .collect();
            let opened = (pos[1].x + du[1].x * dt) - (pos[0].x + du[0].x * dt);
            assert!(
                (opened - 0.8 * l0).abs() < 1e-9 * l0,
                "dt {dt}: the pair opens to {} l0",
                opened / l0
            );
            let pos = vec![Vec3::zeros(), Vec3::new(0.5 * l0, 0.0, 0.0)];
            let du1 = ds_velocity_change(&pos, &kind, 1, &[0], &c);
            let gap = 0.3 * l0 / dt;
            let formula = dt * 0.5 * gap * gap * kernel(0.5 * l0, c.re) / (0.5 * l0) * c.d_over_n0;
            assert!(
                (du1.x - formula).abs() < 1e-12 * formula,
                "{} {formula}",
                du1.x
            );
        }
    }

    /// A pair approaching head-on at closing speed v below l_DS is stopped within a bounded number of
    /// steps and never closer than half its starting distance: the repulsion grows with the square of
    /// the overlap, so an approach at 0.5 m/s (about 30 times the still-water noise) cannot pass.
    #[test]
    fn an_approach_is_stopped() {
        let (l0, dt) = (0.004, 2e-4);
        let c = DsConstants {
            l_ds: 0.8 * l0,
            re: 3.1 * l0,
            d_over_n0: 2.0 / 13.5132,
            dt,
        };
        let kind = vec![Kind::Fluid; 2];
        let mut pos = vec![Vec3::zeros(), Vec3::new(0.8 * l0, 0.0, 0.0)];
        let mut vel = vec![Vec3::new(0.25, 0.0, 0.0), Vec3::new(-0.25, 0.0, 0.0)];
        let mut closest = f64::MAX;
        for _ in 0..200 {
            for i in 0..2 {
                pos[i] += vel[i] * dt;
            }
            let du: Vec<Vec3> = (0..2)
                .map(|i| ds_velocity_change(&pos, &kind, i, &[1 - i as u32], &c))
                .collect();
            for i in 0..2 {
                vel[i] += du[i];
                pos[i] += du[i] * dt;
            }
            closest = closest.min((pos[1] - pos[0]).norm());
            assert!((vel[0] + vel[1]).norm() < 1e-12);
        }
        assert!(closest > 0.4 * l0, "closest {closest}");
        assert!(vel[1].x - vel[0].x > 0.0, "still approaching: {vel:?}");
    }
}
