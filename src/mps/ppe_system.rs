//! The PPE of one step on this rank (docs/method.md "The pressure Poisson equation"): which particles
//! are unknowns and their global numbering, the assembly of their rows ([`crate::mps::ppe_rows`]), the
//! solve, and the pressure it gives, walls included.

use crate::base::geometry::Vec3;
use crate::config::case::PpeSource;
use crate::mps::fault;
use crate::mps::operators::NearPairs;
use crate::mps::ppe_rows::{
    build_row, checked_first_row, predicted_velocities, LapWeight, PpeRole, RowConstants, RowData,
    SourceForm, DIRICHLET, DRY_WALL, NEUMANN,
};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::petsc::PetscInt;
use crate::solver::ppe::{PpeError, PpeStats};
use crate::solver::stages::Timed;

impl Fluid<'_> {
    /// True when owned particle i is a PPE unknown: fluid off the surface, and active walls off the
    /// surface when walls solve the PPE.
    fn is_unknown(&self, i: usize) -> bool {
        let k = self.p.kind[i];
        !self.surface[i] && (k == Kind::Fluid || (self.active_wall[i] && self.params.wall_ppe))
    }

    /// True when owned particle i is an active wall above the water: no fluid within the Laplacian
    /// radius lies above a point half a spacing below it, along the body force rho (g - a).
    fn is_dry_wall(&self, i: usize) -> bool {
        if self.p.kind[i] != Kind::Wall || !self.active_wall[i] {
            return false;
        }
        let at = self.p.pos[i];
        let down = self.body_force_at(&at).normalize();
        let (re2, half) = (self.lap.re * self.lap.re, 0.5 * self.params.l0);
        !self.nbrs.of(i).iter().any(|&k| {
            let d = self.p.pos[k as usize] - at;
            self.p.kind[k as usize] == Kind::Fluid && d.norm_squared() < re2 && d.dot(&down) <= half
        })
    }

    /// Numbers the unknowns, this rank's after the lower ranks', and gives every local particle its
    /// [`PpeRole`] code; ghosts get theirs from their owner. Returns this rank's first row. Collective.
    pub(super) fn number_unknowns(
        &mut self,
        domain: &Domain,
        report: &mut StepReport,
    ) -> Result<i32, StepError> {
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        self.ppe_index.clear();
        self.ppe_index.resize(n_local, DIRICHLET);
        let n_unknown = (0..n_owned).filter(|&i| self.is_unknown(i)).count() as u64;
        let t = Timed::start(&self.stages, |s| s.halo);
        let offset = domain.exclusive_scan_u64(n_unknown);
        report.unknowns = domain.sum_u64(n_unknown);
        report.imbalance = domain.imbalance(n_unknown as f64);
        let first_row = checked_first_row(offset, report.unknowns)?;
        let mut next = first_row;
        for i in 0..n_owned {
            if self.is_unknown(i) {
                self.ppe_index[i] = next;
                next += 1;
            }
        }
        for i in 0..n_owned {
            let k = self.p.kind[i];
            let dirichlet = self.surface[i] && (k == Kind::Fluid || self.params.wall_ppe);
            if !PpeRole::of(self.ppe_index[i]).is_unknown() && !dirichlet {
                self.ppe_index[i] = if self.params.dry_walls_air && self.is_dry_wall(i) {
                    DRY_WALL
                } else {
                    NEUMANN
                };
            }
        }
        domain.update_ghosts_i32(&mut self.ppe_index, n_owned)?;
        for i in n_owned..n_local {
            if !self.in_scene[i] || self.p.kind[i] == Kind::Dummy {
                self.ppe_index[i] = NEUMANN;
            }
        }
        report.halo_s += t.stop();
        Ok(first_row)
    }

    /// The rows' constants at the step `dt`, of the case's Laplacian and source.
    fn row_constants(&self, dt: f64) -> RowConstants {
        let prm = &self.params;
        let hl = prm.higher_order_laplacian;
        let (re, factor) = (self.hs.re, self.hs.source_factor);
        RowConstants {
            lap_factor: if hl {
                self.hl.laplacian_factor
            } else {
                self.lap.laplacian_factor(prm.dim)
            },
            re_lap: self.lap.re,
            d_over_n0: prm.dim as f64 / self.nd.n0,
            n0: self.nd.n0,
            kc: 1.0 / (prm.sound_speed * dt).powi(2),
            gamma: prm.gamma_at(dt),
            rho: prm.density,
            dt,
            filled_n0: prm
                .ppe_surface_filled
                .then_some(if hl { self.hl.k0 } else { self.lap.n0 }),
            lap_weight: if hl {
                LapWeight::HigherOrder {
                    re: self.hl.re,
                    dim: prm.dim,
                }
            } else {
                LapWeight::Standard
            },
            source: match prm.ppe_source {
                PpeSource::Mixed => SourceForm::Mixed,
                PpeSource::Hs => SourceForm::Hs { re, factor },
                PpeSource::Ecs => SourceForm::Ecs { re, factor },
            },
        }
    }

    /// The rows of this rank's unknowns ([`build_row`]), the previous pressure as the initial guess.
    pub(super) fn assemble(&mut self, first_row: i32, dt: f64, report: &mut StepReport) {
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        if self.params.ppe_wall_head {
            // The buffer is kept across steps; taken out while body_force_at borrows self.
            let mut head = std::mem::take(&mut self.head);
            head.clear();
            head.extend((0..self.p.len()).map(|i| match self.p.kind[i] {
                Kind::Fluid => Vec3::zeros(),
                _ => self.body_force_at(&self.p.pos[i]),
            }));
            self.head = head;
            if self.params.ppe_wall_predicted {
                let lift = dt / self.params.density;
                predicted_velocities(
                    &self.p.vel,
                    &self.ppe_index,
                    &self.head,
                    lift,
                    &mut self.div_vel,
                );
            }
        }
        let prm = &self.params;
        let c = self.row_constants(dt);
        let d = RowData {
            pos: &self.p.pos,
            vel: if prm.ppe_wall_predicted {
                &self.div_vel
            } else {
                &self.p.vel
            },
            code: &self.ppe_index,
            dirichlet: &self.dirichlet,
            number_density: &self.number_density,
            pressure: &self.p.pressure,
            head: prm.ppe_wall_head.then_some(&self.head[..]),
        };
        self.sys.clear();
        self.sys.upper_only = self.ppe.takes_upper_triangle();
        self.sys.first_row = first_row as usize;
        self.sys.global_rows = report.unknowns as usize;
        let mut row: Vec<(PetscInt, f64)> = Vec::with_capacity(256);
        // With one radius for both the number-density pairs at r* are the Laplacian's, weights
        // included: the row reads them instead of taking every distance again.
        let same_radius = self.lap.re == self.nd.re;
        let mut pairs = NearPairs::default();
        for i in 0..self.p.n_owned {
            if !PpeRole::of(d.code[i]).is_unknown() {
                continue;
            }
            let lap = if same_radius {
                self.near.of(i)
            } else {
                pairs.gather(d.pos, &d.pos[i], self.nbrs.of(i), c.re_lap);
                (pairs.j(), pairs.w())
            };
            let rhs = build_row(&d, &c, i, self.near.of(i), lap, &mut row);
            self.sys.push_row(&row, rhs, d.pressure[i]);
        }
        report.operators_s += t_ops.stop();
    }

    /// Solves the PPE. A divergence is reported at the particle of the largest |right-hand side|.
    /// Collective.
    pub(super) fn solve(
        &mut self,
        domain: &Domain,
        step: u64,
        time: f64,
    ) -> Result<PpeStats, StepError> {
        self.solution.clear();
        self.solution.resize(self.sys.rows(), 0.0);
        match self.ppe.solve(domain.comm(), &self.sys, &mut self.solution) {
            Ok(s) => Ok(s),
            // The KSP reason is global, so every rank is here together.
            Err(source @ PpeError::Diverged { .. }) => {
                Err(self.locate_divergence(domain, source, step, time))
            }
            Err(e) => Err(e.into()),
        }
    }

    /// P^(n+1) from the solution, negative values clamped to zero (docs/method.md "Departures"); surface
    /// and outside particles take their Dirichlet value; with extrapolated wall pressure the walls take
    /// theirs from the fluid. Ghosts included.
    pub(super) fn set_pressure(
        &mut self,
        domain: &Domain,
        report: &mut StepReport,
    ) -> Result<(), StepError> {
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        let mut k = 0;
        for i in 0..n_owned {
            if PpeRole::of(self.ppe_index[i]).is_unknown() {
                self.p.pressure[i] = self.solution[k].max(0.0);
                k += 1;
            } else {
                self.p.pressure[i] = self.dirichlet[i];
            }
        }
        let t = Timed::start(&self.stages, |s| s.halo);
        domain.update_ghosts_f64(&mut self.p.pressure, n_owned)?;
        for i in n_owned..n_local {
            if self.p.kind[i] == Kind::Dummy || !PpeRole::of(self.ppe_index[i]).is_unknown() {
                self.p.pressure[i] = self.dirichlet[i];
            }
        }
        report.halo_s += t.stop();
        if !self.params.wall_ppe {
            let t_ops = Timed::start(&self.stages, |s| s.operators);
            self.extrapolate_wall_pressure(n_owned);
            report.operators_s += t_ops.stop();
            let t = Timed::start(&self.stages, |s| s.halo);
            domain.update_ghosts_f64(&mut self.p.pressure, n_owned)?;
            report.halo_s += t.stop();
        }
        Ok(())
    }

    /// The diverged PPE's diagnostic: the particle of the largest |right-hand side| (a NaN first) over all
    /// ranks, where the system is most out of balance. Collective.
    fn locate_divergence(
        &self,
        domain: &Domain,
        source: PpeError,
        step: u64,
        time: f64,
    ) -> StepError {
        let rows: Vec<usize> = (0..self.p.n_owned)
            .filter(|&i| PpeRole::of(self.ppe_index[i]).is_unknown())
            .collect();
        let key = |b: f64| if b.is_nan() { f64::INFINITY } else { b.abs() };
        let local = rows
            .iter()
            .zip(&self.sys.rhs)
            .max_by(|a, b| key(*a.1).total_cmp(&key(*b.1)))
            .map(|(&i, &b)| (b.abs(), self.p.id[i], self.p.pos[i]));
        let at = fault::global_argmax(domain, local);
        let (value, id, pos) = at.map_or((f64::NAN, u64::MAX, Vec3::zeros()), |l| {
            (l.value, l.id, l.pos)
        });
        StepError::PpeDiverged {
            source: Box::new(source),
            value,
            id,
            x: pos.x,
            y: pos.y,
            z: pos.z,
            step,
            time,
        }
    }
}
