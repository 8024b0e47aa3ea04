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
//! With `ds_walls = "mirror"` the wall and dummy particles take no part, and each fluid particle
//! closer than l_DS/2 to an inner wall surface meets its own mirror image across that surface instead:
//! a pair at r = 2d (d the distance to the surface) with the same dP_DS and hold, along the wall's
//! normal. The image moves with the particle, so it is an equal partner (share 1/2): the pair is
//! restored to l_DS when the particle is l_DS/2 from the surface. The wall particles' lattice leaves
//! holes: in 3D a point of the surface midway between four first-layer particles is 0.87 l0 from
//! each, past l_DS = 0.8 l0, so a particle can cross the surface there before any wall particle
//! repels it. The mirror has no holes.
//!
//! dP_DS,ij is symmetric and e_ij antisymmetric, so between fluid particles the pair's momentum is
//! conserved exactly. Every pair acts, approaching or not: it is a pressure that holds a minimum
//! spacing, not an impulse; it vanishes for r >= l_DS. All updates are computed before any particle
//! moves, so the outcome does not depend on the particle order or the partition.

use crate::base::geometry::{TankBox, Vec3};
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
    /// Wall and dummy neighbours take part (false with mirror walls).
    pub wall_pairs: bool,
    /// l_DS between two free-surface fluid particles (`ds_surface_alpha` l0; l_ds when unset).
    pub l_ds_surface: f64,
}

/// The velocity change of one pair at distance r along `rij` (from i to j), against a partner of
/// mass share `share` (module doc), held so that it restores no more than its share of the gap.
#[inline]
fn ds_pair(rij: &Vec3, r: f64, share: f64, c: &DsConstants) -> Vec3 {
    let gap = (c.l_ds - r) / c.dt;
    // -dt/rho * (dP/r) e_ij W with dP = rho share gap^2.
    let mut m = c.dt * share * gap * gap * kernel(r, c.re) / (r * r);
    // Below about 0.28 l0 in 2D (0.12 l0 in 3D) W/r would move i by more than its share of the
    // gap, and the pair past l_DS: the pair's change is held to the speed that restores l_DS.
    if m * r * c.d_over_n0 > share * gap {
        m = share * gap / (r * c.d_over_n0);
    }
    rij * m
}

/// The velocity change of fluid particle i at body-frame position `b` from its mirror images across
/// the inner surfaces of `tank` closer than l_DS/2 (module doc), in the body frame; without the
/// factor D/n0, as [`ds_velocity_change`] sums it.
pub fn ds_mirror_change(b: &Vec3, tank: &TankBox, c: &DsConstants) -> Vec3 {
    let mut du = Vec3::zeros();
    let upper = [tank.length, tank.height, tank.breadth];
    let axes = if tank.dim == 3 { 3 } else { 2 };
    for a in 0..axes {
        let has_upper = a != 1 || tank.lid;
        for (d, inward) in [(b[a], 1.0), (upper[a] - b[a], -1.0)] {
            if (inward < 0.0 && !has_upper) || d <= 0.0 || 2.0 * d >= c.l_ds {
                continue;
            }
            let mut to_mirror = Vec3::zeros();
            to_mirror[a] = -2.0 * d * inward;
            // The image moves with the particle, as an equal partner: share 1/2.
            du -= ds_pair(&to_mirror, 2.0 * d, 0.5, c);
        }
    }
    du
}

/// The velocity change -dt/rho grad P_DS,i of fluid particle i from its candidate neighbours `js`
/// (module doc). With `surface` (the free-surface fluid particles, ghosts included) a pair of two
/// of them is held at `l_ds_surface` instead of `l_ds`.
pub fn ds_velocity_change(
    pos: &[Vec3],
    kind: &[Kind],
    surface: Option<&[bool]>,
    i: usize,
    js: &[u32],
    c: &DsConstants,
) -> Vec3 {
    let on_surface = surface.filter(|s| s[i]);
    let reach = if on_surface.is_some() {
        c.l_ds.max(c.l_ds_surface)
    } else {
        c.l_ds
    };
    let pi = pos[i];
    let mut du = Vec3::zeros();
    for &j in js {
        let j = j as usize;
        if !c.wall_pairs && kind[j] != Kind::Fluid {
            continue;
        }
        let rij = pos[j] - pi;
        let r2 = rij.norm_squared();
        if clearly_beyond(r2, reach) {
            continue;
        }
        let l_ds = match on_surface {
            Some(s) if s[j] => c.l_ds_surface,
            _ => c.l_ds,
        };
        let r = r2.sqrt();
        if r >= l_ds || r == 0.0 {
            continue;
        }
        let share = if kind[j] == Kind::Fluid { 0.5 } else { 1.0 };
        du -= ds_pair(&rij, r, share, &DsConstants { l_ds, ..*c });
    }
    du * c.d_over_n0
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
        let surface_pairs = self.params.ds_surface_distance;
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.update_ghosts_vec3(&mut self.p.pos, n_owned)?;
        // The Lind shift has brought the ghosts' flags already.
        if surface_pairs.is_some() && self.params.lind_shift.is_none() {
            let mut flags: Vec<u8> = self.surface.iter().map(|&s| u8::from(s)).collect();
            domain.update_ghosts_u8(&mut flags, n_owned)?;
            for (s, &b) in self.surface.iter_mut().zip(&flags).skip(n_owned) {
                *s = b != 0;
            }
        }
        report.halo_s += t.stop();
        if let Some(pose) = self.pose {
            self.check_lists(domain, &pose, report);
        }
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let mirror = self.params.ds_mirror_walls;
        let c = DsConstants {
            l_ds,
            re: self.nd.re,
            d_over_n0: self.params.dim as f64 / self.nd.n0,
            dt,
            wall_pairs: !mirror,
            l_ds_surface: surface_pairs.unwrap_or(l_ds),
        };
        let (pos, kind, tank) = (&self.p.pos, &self.p.kind, &self.tank);
        let pose = self.pose.filter(|_| mirror);
        let fluid_surface: Option<Vec<bool>> = surface_pairs.map(|_| {
            (self.surface.iter().zip(kind))
                .map(|(&s, &k)| s && k == Kind::Fluid)
                .collect()
        });
        // After the Lind shift its pass has found the pairs within reach; otherwise every candidate.
        let lists = if self.close_fresh {
            &self.close
        } else {
            &self.nbrs
        };
        self.close_fresh = false;
        let du: Vec<Vec3> = (0..n_owned)
            .map(|i| {
                if kind[i] != Kind::Fluid {
                    return Vec3::zeros();
                }
                let mut du =
                    ds_velocity_change(pos, kind, fluid_surface.as_deref(), i, lists.of(i), &c);
                if let Some(pose) = &pose {
                    let body = ds_mirror_change(&pose.to_body(&pos[i]), tank, &c);
                    du += pose.vector_to_world(&body) * c.d_over_n0;
                }
                du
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

    /// The 2D constants of the tests: l_DS 0.8 l0 (surface pairs too), re 3.1 l0, n0 of the lattice.
    fn constants_2d(l0: f64, dt: f64) -> DsConstants {
        DsConstants {
            l_ds: 0.8 * l0,
            re: 3.1 * l0,
            d_over_n0: 2.0 / 13.5132,
            dt,
            wall_pairs: true,
            l_ds_surface: 0.8 * l0,
        }
    }

    /// With l_DS 0.8 l0 and 0.95 l0 between surface particles, three fluid particles 0.9 l0 apart in
    /// a row, the first two on the surface: that pair is pushed apart, with the change a pair 0.9 l0
    /// apart gets at l_DS = 0.95 l0 everywhere; the surface-interior pair is left alone; and without
    /// the flags nothing acts.
    #[test]
    fn surface_pairs_are_held_at_their_own_spacing() {
        let (l0, dt) = (0.004, 1e-3);
        let pos: Vec<Vec3> = (0..3)
            .map(|k| Vec3::new(0.9 * l0 * k as f64, 0.0, 0.0))
            .collect();
        let kind = vec![Kind::Fluid; 3];
        let surface = [true, true, false];
        let c = DsConstants {
            l_ds_surface: 0.95 * l0,
            ..constants_2d(l0, dt)
        };
        let du0 = ds_velocity_change(&pos, &kind, Some(&surface), 0, &[1, 2], &c);
        let du1 = ds_velocity_change(&pos, &kind, Some(&surface), 1, &[0, 2], &c);
        let du2 = ds_velocity_change(&pos, &kind, Some(&surface), 2, &[0, 1], &c);
        assert!(du0.x < 0.0 && du1.x > 0.0, "{du0:?} {du1:?}");
        assert!((du0 + du1).norm() < 1e-12 * du0.norm(), "{du0:?} {du1:?}");
        assert_eq!(du2, Vec3::zeros());
        let wide = DsConstants {
            l_ds: 0.95 * l0,
            ..c
        };
        let reference = ds_velocity_change(&pos, &kind, None, 0, &[1], &wide);
        assert!(
            (du0 - reference).norm() < 1e-12 * reference.norm(),
            "{du0:?} {reference:?}"
        );
        assert_eq!(
            ds_velocity_change(&pos, &kind, None, 0, &[1, 2], &c),
            Vec3::zeros()
        );
    }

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
        let c = constants_2d(l0, dt);
        let du0 = ds_velocity_change(&pos, &kind, None, 0, &[1], &c);
        let du1 = ds_velocity_change(&pos, &kind, None, 1, &[0], &c);
        assert!(du0.x < 0.0 && du1.x > 0.0, "{du0:?} {du1:?}");
        assert!((du0 + du1).norm() < 1e-12 * du0.norm(), "{du0:?} {du1:?}");
        let far = ds_velocity_change(&pos, &kind, None, 2, &[3], &c);
        assert_eq!(far, Vec3::zeros());
        let wall = vec![Kind::Fluid, Kind::Wall, Kind::Fluid, Kind::Fluid];
        let du_wall = ds_velocity_change(&pos, &wall, None, 0, &[1], &c);
        assert!((du_wall - du0 * 2.0).norm() < 1e-12 * du0.norm());
    }

    /// In 3D a fluid particle 0.1 l0 inside the bottom, above the hole between four first-layer wall
    /// particles, is 0.93 l0 from each: the wall particles do not hold it, the mirror does, and no
    /// further than l_DS/2 from the surface in one step.
    #[test]
    fn the_mirror_holds_a_particle_off_a_hole_of_the_wall_lattice() {
        let (l0, dt) = (0.004, 1e-3);
        let tank = TankBox {
            length: 0.2,
            height: 0.2,
            breadth: 0.1,
            dim: 3,
            lid: true,
        };
        let (x0, z0) = (0.1, 0.05);
        let mut pos = vec![Vec3::new(x0, 0.1 * l0, z0)];
        for (dx, dz) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
            pos.push(Vec3::new(x0 + dx * l0, -0.5 * l0, z0 + dz * l0));
        }
        let kind = vec![Kind::Fluid, Kind::Wall, Kind::Wall, Kind::Wall, Kind::Wall];
        let mut c = DsConstants {
            l_ds: 0.8 * l0,
            re: 3.1 * l0,
            d_over_n0: 3.0 / 120.0,
            dt,
            wall_pairs: true,
            l_ds_surface: 0.8 * l0,
        };
        let js = [1, 2, 3, 4];
        assert_eq!(
            ds_velocity_change(&pos, &kind, None, 0, &js, &c),
            Vec3::zeros()
        );
        c.wall_pairs = false;
        let du = ds_velocity_change(&pos, &kind, None, 0, &js, &c)
            + ds_mirror_change(&pos[0], &tank, &c) * c.d_over_n0;
        assert!(du.x == 0.0 && du.z == 0.0 && du.y > 0.0, "{du:?}");
        let y = pos[0].y + du.y * dt;
        assert!(
            y > 0.1 * l0 && y <= 0.4 * l0 * (1.0 + 1e-12),
            "to {} l0",
            y / l0
        );
        // At the lattice's resting distance, l0/2, the mirror is at l0: past l_DS, no change.
        let rest = Vec3::new(x0, 0.5 * l0, z0);
        assert_eq!(ds_mirror_change(&rest, &tank, &c), Vec3::zeros());
    }

    /// Two fluid particles 0.1 l0 apart are moved apart by at most the gap to l_DS in one step, at any
    /// dt (the kernel's W/r alone would push them 2.6x past it); at 0.5 l0 the hold does not act (the
    /// change equals the formula's).
    #[test]
    fn a_very_close_pair_is_not_pushed_past_l_ds() {
        let l0 = 0.008;
        let kind = vec![Kind::Fluid; 2];
        for dt in [2e-3, 2.5e-4] {
            let c = constants_2d(l0, dt);
            let pos = vec![Vec3::zeros(), Vec3::new(0.1 * l0, 0.0, 0.0)];
            let du: Vec<Vec3> = (0..2)
                .map(|i| ds_velocity_change(&pos, &kind, None, i, &[1 - i as u32], &c))
                .collect();
            let opened = (pos[1].x + du[1].x * dt) - (pos[0].x + du[0].x * dt);
            assert!(
                (opened - 0.8 * l0).abs() < 1e-9 * l0,
                "dt {dt}: the pair opens to {} l0",
                opened / l0
            );
            let pos = vec![Vec3::zeros(), Vec3::new(0.5 * l0, 0.0, 0.0)];
            let du1 = ds_velocity_change(&pos, &kind, None, 1, &[0], &c);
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
        let c = constants_2d(l0, dt);
        let kind = vec![Kind::Fluid; 2];
        let mut pos = vec![Vec3::zeros(), Vec3::new(0.8 * l0, 0.0, 0.0)];
        let mut vel = vec![Vec3::new(0.25, 0.0, 0.0), Vec3::new(-0.25, 0.0, 0.0)];
        let mut closest = f64::MAX;
        for _ in 0..200 {
            for i in 0..2 {
                pos[i] += vel[i] * dt;
            }
            let du: Vec<Vec3> = (0..2)
                .map(|i| ds_velocity_change(&pos, &kind, None, i, &[1 - i as u32], &c))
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
