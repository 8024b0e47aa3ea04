//! Particle shifting with a free-surface treatment, a phase after the corrector (docs/stability.md,
//! "Cures measured"; Lind et al. 2012, Skillen et al. 2013, Khayyer et al. 2017).
//!
//! At r^(n+1), over every neighbour j within the number-density radius re:
//!
//! ```text
//! grad C_i = D/n0 sum_j (r_j - r_i) / r_ij^2 W(r_ij)          (points toward the crowded side)
//! dr_i     = -(A l0 |u_i| dt + A_floor l0^2) grad C_i          (Fickian; Skillen's D = A h |u| dt)
//! dr_i    <- (I - n n^T) dr_i   for a free-surface particle (n = F_i/|F_i|) and a particle within
//!                                re of one (n of the nearest such particle: its support is cut by the
//!                                surface, so its grad C has a normal part): no shift across the surface
//! |dr_i|  <= 0.1 l0
//! u_i     <- u_i + (grad u)_i . dr_i,  (grad u)_i . dr = D/n0 sum_j (u_j - u_i) (r_ij . dr)/r_ij^2 W
//!                                                      = D/n0 G_i dr,  G_i = sum_j (u_j - u_i) r_ij^T/r_ij^2 W
//! P_i     <- P_i + (grad P)_i . dr_i,  (grad P)_i = D/n0 sum_j (P_j - P_i) r_ij/r_ij^2 W
//!                                      (with `shifting_pressure`)
//! ```
//!
//! Every shift and velocity correction is computed from the positions and velocities before any
//! particle moves, so the result does not depend on the particle order or the partition. Particles
//! with n < n0/2 (splashes) are not shifted. The next step's PPE recomputes the pressure; its
//! correction (an option) moves the P^n that the PPE's compressibility term and the CG's first guess
//! read to the shifted position.

use crate::base::geometry::Vec3;
use crate::mps::operators::NearPairs;
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;
use nalgebra::Matrix3;

/// The coefficients of the shift's diffusion coefficient D = a l0 |u| dt + floor l0^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LindShift {
    pub a: f64,
    pub floor: f64,
    /// The pressure is corrected to the shifted position as well as the velocity.
    pub correct_pressure: bool,
}

/// Largest shift per step, in l0.
pub const MAX_SHIFT: f64 = 0.1;

/// What the shift of one particle needs to know about every local particle.
pub struct ShiftFields<'a> {
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub kind: &'a [Kind],
    /// True at a free-surface fluid particle, ghosts included.
    pub fluid_surface: &'a [bool],
    /// Asymmetry F (outward at the surface), ghosts included.
    pub asymmetry: &'a [Vec3],
    /// P^(n+1), walls included, ghosts included.
    pub pressure: &'a [f64],
}

/// Constants of the shift.
#[derive(Debug, Clone, Copy)]
pub struct ShiftConstants {
    pub l0: f64,
    /// Number-density radius, m.
    pub re: f64,
    /// n0 of that radius.
    pub n0: f64,
    pub dim: usize,
    pub dt: f64,
    pub coef: LindShift,
}

/// The shift of one particle: its displacement and the corrections of its velocity and pressure.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Shift {
    pub dr: Vec3,
    pub du: Vec3,
    /// 0 unless `LindShift::correct_pressure`.
    pub dp: f64,
}

/// The shift dr_i and the corrections du_i = (grad u)_i . dr_i and dp_i = (grad P)_i . dr_i of fluid
/// particle i over its candidate neighbours `js` (module doc), in one pass over the pairs within re:
/// the pass sums n_i, grad C_i, the velocity-gradient tensor G_i = sum_j (u_j - u_i) (r_ij / r_ij^2
/// W)^T and sum_j (P_j - P_i) r_ij / r_ij^2 W, so that du_i = D/n0 G_i dr_i once dr_i is known. Zero
/// for a splash particle (n < n0/2). `pairs` is scratch space, reused from particle to particle.
pub fn lind_shift_of(
    f: &ShiftFields,
    c: &ShiftConstants,
    i: usize,
    js: &[u32],
    pairs: &mut NearPairs,
) -> Shift {
    let (pi, ui, p_i) = (f.pos[i], f.vel[i], f.pressure[i]);
    let d_over_n0 = c.dim as f64 / c.n0;
    let (mut n, mut grad_c, mut grad_u) = (0.0, Vec3::zeros(), Matrix3::zeros());
    let mut grad_p = Vec3::zeros();
    let with_p = c.coef.correct_pressure;
    let band2 = c.re * c.re;
    let mut nearest_surface: Option<(f64, usize)> = None;
    // A surface particle takes its own normal: no search for the nearest one.
    let search = !f.fluid_surface[i];
    pairs.gather(f.pos, &pi, js, c.re);
    pairs.set_w_over_r2();
    let found = pairs
        .j()
        .iter()
        .zip(pairs.r2())
        .zip(pairs.w())
        .zip(pairs.quotient());
    for (((&j, &r2), &w), &w_over_r2) in found {
        if w <= 0.0 || r2 == 0.0 {
            continue;
        }
        let j = j as usize;
        let a = (f.pos[j] - pi) * w_over_r2;
        n += w;
        grad_c += a;
        grad_u += (f.vel[j] - ui) * a.transpose();
        if with_p {
            grad_p += a * (f.pressure[j] - p_i);
        }
        if search
            && f.fluid_surface[j]
            && r2 < band2
            && nearest_surface.is_none_or(|(d2, _)| r2 < d2)
        {
            nearest_surface = Some((r2, j));
        }
    }
    if n < 0.5 * c.n0 {
        return Shift::default();
    }
    grad_c *= d_over_n0;
    let speed = ui.norm();
    let diffusion = c.coef.a * c.l0 * speed * c.dt + c.coef.floor * c.l0 * c.l0;
    let mut dr = -grad_c * diffusion;
    let normal_of = if !search {
        Some(i)
    } else {
        nearest_surface.map(|(_, j)| j)
    };
    if let Some(k) = normal_of {
        let a = f.asymmetry[k];
        let m = a.norm();
        if m > 0.0 {
            let nrm = a / m;
            dr -= nrm * nrm.dot(&dr);
        }
    }
    let cap = MAX_SHIFT * c.l0;
    let m = dr.norm();
    if m > cap {
        dr *= cap / m;
    }
    Shift {
        dr,
        du: grad_u * dr * d_over_n0,
        dp: grad_p.dot(&dr) * d_over_n0,
    }
}

impl Fluid<'_> {
    /// The shift of the module doc on every owned fluid particle, when `shifting_model = "lind"`. The
    /// ghosts' positions, velocities, surface flags and asymmetry are brought to r^(n+1) first, and the
    /// lists checked there ([`Fluid::check_lists`]).
    /// Collective.
    pub(super) fn lind_shift(
        &mut self,
        domain: &Domain,
        dt: f64,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        let Some(coef) = self.params.lind_shift else {
            return Ok(());
        };
        let n_owned = self.p.n_owned;
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.update_ghosts_vec3(&mut self.p.pos, n_owned)?;
        domain.update_ghosts_vec3(&mut self.p.vel, n_owned)?;
        domain.update_ghosts_vec3(&mut self.asymmetry, n_owned)?;
        let mut flags: Vec<u8> = self.surface.iter().map(|&s| u8::from(s)).collect();
        domain.update_ghosts_u8(&mut flags, n_owned)?;
        report.halo_s += t.stop();
        if let Some(pose) = self.pose {
            self.check_lists(domain, &pose, report);
        }
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        for (s, &b) in self.surface.iter_mut().zip(&flags).skip(n_owned) {
            *s = b != 0;
        }
        let c = ShiftConstants {
            l0: self.params.l0,
            re: self.nd.re,
            n0: self.nd.n0,
            dim: self.params.dim,
            dt,
            coef,
        };
        let fluid_surface: Vec<bool> = (self.surface.iter().zip(&self.p.kind))
            .map(|(&s, &k)| s && k == Kind::Fluid)
            .collect();
        let f = ShiftFields {
            pos: &self.p.pos,
            vel: &self.p.vel,
            kind: &self.p.kind,
            fluid_surface: &fluid_surface,
            asymmetry: &self.asymmetry,
            pressure: &self.p.pressure,
        };
        // A pair closer than l_DS after the shift was closer than l_DS + 2 MAX_SHIFT l0 before it:
        // those pairs, kept here in the order of the lists, are all the stabilisation has to visit.
        let surface_ds = self.params.ds_surface_distance;
        let reach2 = self.params.ds_distance.map(|l_ds| {
            let r = l_ds.max(surface_ds.unwrap_or(l_ds)) + 2.0 * MAX_SHIFT * c.l0;
            r * r * (1.0 + 1e-9)
        });
        let close = &mut self.close;
        close.start.clear();
        close.start.push(0);
        close.idx.clear();
        let mut pairs = NearPairs::default();
        let mut moves: Vec<Shift> = Vec::with_capacity(n_owned);
        for i in 0..n_owned {
            if f.kind[i] != Kind::Fluid {
                moves.push(Shift::default());
            } else {
                moves.push(lind_shift_of(&f, &c, i, self.nbrs.of(i), &mut pairs));
                if let Some(reach2) = reach2 {
                    let near = pairs.j().iter().zip(pairs.r2());
                    close
                        .idx
                        .extend(near.filter(|&(_, &r2)| r2 <= reach2).map(|(&j, _)| j));
                }
            }
            close.start.push(close.idx.len() as u32);
        }
        self.close_fresh = reach2.is_some();
        for (i, m) in moves.into_iter().enumerate() {
            self.p.pos[i] += m.dr;
            self.p.vel[i] += m.du;
            self.p.pressure[i] += m.dp;
        }
        report.operators_s += t_ops.stop();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mps::neighbors::NeighborList;
    use crate::mps::operators::LatticeConstants;

    /// A square 2D lattice of `nx` x `ny` fluid particles of spacing l0 (the top row y = 0).
    fn block(nx: i32, ny: i32, l0: f64) -> Vec<Vec3> {
        let mut pos = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                pos.push(Vec3::new(i as f64 * l0, -(j as f64) * l0, 0.0));
            }
        }
        pos
    }

    /// The shift of particle i where every particle is interior fluid (no free surface).
    fn interior_shift(
        pos: &[Vec3],
        vel: &[Vec3],
        list: &NeighborList,
        c: &ShiftConstants,
        i: usize,
    ) -> Shift {
        let kind = vec![Kind::Fluid; pos.len()];
        let surface = vec![false; pos.len()];
        let asymmetry = vec![Vec3::zeros(); pos.len()];
        // P = 3 x - 7 y + 2: the pressure correction is its gradient along dr.
        let pressure: Vec<f64> = pos.iter().map(|p| 3.0 * p.x - 7.0 * p.y + 2.0).collect();
        let f = ShiftFields {
            pos,
            vel,
            kind: &kind,
            fluid_surface: &surface,
            asymmetry: &asymmetry,
            pressure: &pressure,
        };
        lind_shift_of(&f, c, i, list.of(i), &mut NearPairs::default())
    }

    fn setup(pos: &[Vec3], l0: f64) -> (NeighborList, ShiftConstants) {
        let nd = LatticeConstants::new(2, l0, 3.1);
        let mut list = NeighborList::default();
        list.build(pos, |_| true, |_| true, nd.re, 2);
        let c = ShiftConstants {
            l0,
            re: nd.re,
            n0: nd.n0,
            dim: 2,
            dt: 1e-3,
            coef: LindShift {
                a: 2.0,
                floor: 0.05,
                correct_pressure: true,
            },
        };
        (list, c)
    }

    /// At a flat free surface the concentration gradient of the top rows points straight down, so a
    /// shift along it would pull them into the fluid (or, one row down, push them up): with the normal
    /// component removed the top three rows of a perfect lattice do not move (round-off: 1e-12 l0), while
    /// a row of the interior in a disordered neighbourhood does.
    #[test]
    fn no_shift_across_a_flat_surface() {
        let l0 = 0.01;
        let pos = block(21, 10, l0);
        let (list, c) = setup(&pos, l0);
        let vel = vec![Vec3::new(0.1, 0.0, 0.0); pos.len()];
        let kind = vec![Kind::Fluid; pos.len()];
        let surface: Vec<bool> = pos.iter().map(|p| p.y > -0.5 * l0).collect();
        let asymmetry: Vec<Vec3> = pos
            .iter()
            .map(|p| Vec3::new(0.0, if p.y > -0.5 * l0 { 1.0 } else { 0.0 }, 0.0))
            .collect();
        let pressure = vec![0.0; pos.len()];
        let f = ShiftFields {
            pos: &pos,
            vel: &vel,
            kind: &kind,
            fluid_surface: &surface,
            asymmetry: &asymmetry,
            pressure: &pressure,
        };
        let plain = vec![false; pos.len()];
        // Middle column, rows 0-2: the rows whose support (3.1 l0) reaches past the surface.
        for row in 0..3 {
            let i = (row * 21 + 10) as usize;
            // Without the surface treatment these rows would move by a visible fraction of l0.
            let f_plain = ShiftFields {
                pos: &pos,
                vel: &vel,
                kind: &kind,
                fluid_surface: &plain,
                asymmetry: &asymmetry,
                pressure: &pressure,
            };
            let dr_plain = lind_shift_of(&f_plain, &c, i, list.of(i), &mut NearPairs::default()).dr;
            assert!(dr_plain.norm() > 1e-5 * l0, "row {row}: {dr_plain:?}");
            let Shift { dr, du, .. } =
                lind_shift_of(&f, &c, i, list.of(i), &mut NearPairs::default());
            assert!(dr.norm() < 1e-12 * l0, "row {row}: {dr:?}");
            assert!(du.norm() < 1e-12, "row {row}: {du:?}");
        }
    }

    /// On a disordered arrangement in a sheared velocity field, the velocity correction D/n0 G_i dr_i
    /// is the sum of the module doc, D/n0 sum_j (u_j - u_i) (r_ij . dr)/r_ij^2 W, taken pair by pair
    /// here: the same terms in another order, so equal to round-off (1e-12 relative).
    #[test]
    fn tensor_correction_is_the_pairwise_sum() {
        let l0 = 0.01;
        let mut pos = block(15, 15, l0);
        let mut seed = 99u64;
        for p in pos.iter_mut() {
            for a in 0..2 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                p[a] += ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.3 * l0;
            }
        }
        let (list, c) = setup(&pos, l0);
        let vel: Vec<Vec3> = pos
            .iter()
            .map(|p| Vec3::new(3.0 * p.y + p.x * p.x * 50.0, -p.x, 0.0))
            .collect();
        let i = 7 * 15 + 7;
        let Shift { dr, du, dp } = interior_shift(&pos, &vel, &list, &c, i);
        assert!(dr.norm() > 1e-4 * l0, "{dr:?}");
        // The corrected gradient is not used: on a disordered support D/n0 sum (P_j - P_i) r_ij/r^2 W
        // of a linear P is exact only to first order, so the pairwise sum is the reference.
        let mut grad_p = Vec3::zeros();
        for &j in list.of(i) {
            let j = j as usize;
            let rij = pos[j] - pos[i];
            let w = crate::mps::operators::kernel(rij.norm(), c.re);
            if w > 0.0 {
                grad_p += rij * ((3.0 * rij.x - 7.0 * rij.y) * w / rij.norm_squared());
            }
        }
        let want_p = grad_p.dot(&dr) * c.dim as f64 / c.n0;
        assert!(
            (dp - want_p).abs() < 1e-12 * want_p.abs(),
            "{dp} vs {want_p}"
        );
        let mut want = Vec3::zeros();
        for &j in list.of(i) {
            let j = j as usize;
            let rij = pos[j] - pos[i];
            let w = crate::mps::operators::kernel(rij.norm(), c.re);
            if w > 0.0 {
                want += (vel[j] - vel[i]) * (rij.dot(&dr) * w / rij.norm_squared());
            }
        }
        want *= c.dim as f64 / c.n0;
        assert!(want.norm() > 0.0);
        assert!(
            (du - want).norm() < 1e-12 * want.norm(),
            "{du:?} vs {want:?}"
        );
    }

    /// A particle displaced toward one neighbour moves back toward the lattice site (the shift points
    /// down the concentration gradient), stays within the 0.1 l0 bound, and in a uniform velocity
    /// field the Taylor correction adds nothing (grad u = 0).
    #[test]
    fn shift_restores_a_displaced_particle() {
        let l0 = 0.01;
        let mut pos = block(15, 15, l0);
        let i = 7 * 15 + 7;
        pos[i].x += 0.2 * l0;
        let (list, c) = setup(&pos, l0);
        let vel = vec![Vec3::new(0.3, -0.2, 0.0); pos.len()];
        let Shift { dr, du, dp } = interior_shift(&pos, &vel, &list, &c, i);
        assert!(dr.x < 0.0, "{dr:?}");
        // A linear pressure on the lattice around the displaced particle: the correction is within
        // 10% of grad P . dr = 3 dr_x - 7 dr_y (the MPS gradient is exact on the lattice, and one
        // displaced particle perturbs it at first order in its offset).
        let exact = 3.0 * dr.x - 7.0 * dr.y;
        assert!((dp - exact).abs() < 0.1 * exact.abs(), "{dp} vs {exact}");
        assert!(dr.y.abs() < 1e-12 * l0, "{dr:?}");
        assert!(dr.norm() <= MAX_SHIFT * l0 * (1.0 + 1e-12));
        assert!(du.norm() < 1e-12, "{du:?}");
    }
}
