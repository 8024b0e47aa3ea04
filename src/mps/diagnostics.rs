//! The step's diagnostics: the global reductions into [`StepReport`] (counts, energies, speeds, the
//! fluid moment and its check from the angular momentum, the guards' counters).

use crate::base::geometry::Pose;
use crate::mps::step::{Fluid, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;

/// The values of this rank the diagnostics reduce that earlier phases computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Local {
    /// Angular momentum of the fluid at the start of the step, kg m^2/s.
    pub l_start: f64,
    /// Moment of the walls' pressure and the side walls' shear on the fluid, N m.
    pub q: f64,
    /// Particles mirrored by the wall guard.
    pub guarded: u64,
    /// Change of this rank's fluid E_k + E_p over each group of phases, then of its E_k, J
    /// ([`StepReport::energy_change`]).
    pub energy_change: [f64; 8],
}

impl Fluid<'_> {
    /// Reduces over all ranks, at r^(n+1): the particle counts; E_k = sum m |u|^2 / 2 and
    /// E_p = sum m g y over the fluid; max |u|; max |u^(n+1) - u^n| / dt (before collisions); the fluid's
    /// centroid offset x_c; the moment Q on the walls; its check -dL/dt + sum m (x - c_x)(-g), L the
    /// angular momentum about the axis; the guards' counters. Collective.
    pub(super) fn diagnostics(
        &self,
        domain: &Domain,
        dt: f64,
        pose: &Pose,
        local: &Local,
        report: &mut StepReport,
    ) {
        let prm = &self.params;
        let mass = prm.mass();
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        let (mut ke, mut pe, mut vmax, mut amax): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
        let mut xsum = 0.0;
        let mut counts = (0u64, 0u64, 0u64);
        let mut through = 0u64;
        for i in 0..n_owned {
            match self.p.kind[i] {
                Kind::Fluid => counts.0 += 1,
                Kind::Wall => counts.1 += 1,
                Kind::Dummy => {}
            }
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            if self.surface[i] && self.in_scene[i] {
                counts.2 += 1;
            }
            amax = amax.max((self.u_new[i] - self.u_old[i]).norm_squared());
            let s2 = self.p.vel[i].norm_squared();
            vmax = vmax.max(s2);
            ke += 0.5 * mass * s2;
            pe += mass * prm.gravity * self.p.pos[i].y;
            xsum += self.p.pos[i].x - pose.center.x;
            through += u64::from(self.tank.is_outside(&self.p.body[i], 0.5 * prm.l0));
        }
        report.q_fluid = domain.sum_f64(local.q);
        report.kinetic_energy = domain.sum_f64(ke);
        report.potential_energy = domain.sum_f64(pe);
        report.max_speed = domain.max_f64(vmax.sqrt());
        report.max_accel = domain.max_f64(amax.sqrt() / dt);
        report.fluid = domain.sum_u64(counts.0);
        report.wall = domain.sum_u64(counts.1);
        report.surface = domain.sum_u64(counts.2);
        report.fluid_x_c = domain.sum_f64(xsum) / (report.fluid.max(1) as f64);
        report.ghost_ratio = domain.max_f64((n_local - n_owned) as f64 / n_owned.max(1) as f64);
        let dl = domain.sum_f64(self.angular_momentum(pose) - local.l_start);
        // Moment of the weight: sum m (x - c_x) (-g) about z.
        let weight = -mass * prm.gravity * domain.sum_f64(xsum);
        report.q_fluid_momentum = -dl / dt + weight;
        report.through_wall = domain.sum_u64(through);
        report.wall_guard = domain.sum_u64(local.guarded);
        report.energy_change = local.energy_change;
        domain.sum_f64s(&mut report.energy_change);
    }

    /// [E_k, E_p] = sum m [|u|^2 / 2, g y] over the owned fluid particles (world frame).
    pub(super) fn energies(&self) -> [f64; 2] {
        let prm = &self.params;
        let (mut ke, mut pe) = (0.0, 0.0);
        for i in (0..self.p.n_owned).filter(|&i| self.p.kind[i] == Kind::Fluid) {
            ke += 0.5 * self.p.vel[i].norm_squared();
            pe += prm.gravity * self.p.pos[i].y;
        }
        [prm.mass() * ke, prm.mass() * pe]
    }

    /// Angular momentum about the roll axis (z) of the owned fluid particles, L = sum m (r - c) x u.
    pub(super) fn angular_momentum(&self, pose: &Pose) -> f64 {
        let m = self.params.mass();
        let c = pose.center;
        (0..self.p.n_owned)
            .filter(|&i| self.p.kind[i] == Kind::Fluid)
            .map(|i| {
                let (r, v) = (self.p.pos[i] - c, self.p.vel[i]);
                m * (r.x * v.y - r.y * v.x)
            })
            .sum()
    }
}
