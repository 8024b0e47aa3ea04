//! The run's output: the series (its columns are one table, [`COLUMNS`], that the header and every row
//! are taken from; [`open_series`] starts it or resumes a checkpoint's), the particle snapshots with
//! their XDMF index ([`write_snapshot`]) and the checkpoints, each step in [`Run::output`].

use super::sim::{on_root, Run, RunOptions, SimError};
use crate::base::geometry::Pose;
use crate::config::case::Case;
use crate::config::case::OutputSpec;
use crate::io::checkpoint::{self, CheckpointError, RunState};
use crate::io::probes::Probes;
use crate::io::{self, SeriesWriter, SnapshotData, XdmfEntry};
use crate::mps::step::{Fluid, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::enter;
use crate::tank::motion::MotionSample;
use std::path::Path;

/// The values one series row is taken from.
pub struct Row<'r> {
    pub t: f64,
    pub dt: f64,
    /// Wall-clock seconds of the step.
    pub wall_step: f64,
    pub rebalances: u64,
    /// Tries of this step rejected for a Courant violation before the one taken.
    pub retries: u64,
    /// Surge front position (NaN without fluid).
    pub front: f64,
    pub report: &'r StepReport,
    pub sample: &'r MotionSample,
    /// The fluid's energy change by phase since the previous row (E_k + E_p, then E_k), J.
    pub energy: [f64; 8],
}

/// A series column: its name and its value in a row.
pub type Column = (&'static str, fn(&Row) -> f64);

/// The series columns, in file order; docs/output.md documents each one. The header and every row are
/// taken from this one table.
pub const COLUMNS: [Column; 44] = [
    ("t", |r| r.t),
    ("dt", |r| r.dt),
    ("ppe_iterations", |r| r.report.ppe.iterations as f64),
    ("ppe_residual", |r| r.report.ppe.residual),
    ("ppe_unknowns", |r| r.report.unknowns as f64),
    ("max_speed", |r| r.report.max_speed),
    ("n_fluid", |r| r.report.fluid as f64),
    ("n_wall", |r| r.report.wall as f64),
    ("n_surface", |r| r.report.surface as f64),
    ("kinetic_energy", |r| r.report.kinetic_energy),
    ("potential_energy", |r| r.report.potential_energy),
    ("phi", |r| r.sample.phi),
    ("phi_dot", |r| r.sample.phi_dot),
    ("phi_ddot", |r| r.sample.phi_ddot),
    ("xi", |r| r.sample.xi),
    ("xi_dot", |r| r.sample.xi_dot),
    ("q_fluid", |r| r.report.q_fluid),
    ("q_excitation", |r| r.sample.q_excitation),
    ("q_damp", |r| r.sample.q_damp),
    ("fluid_x_c", |r| r.report.fluid_x_c),
    ("q_fluid_momentum", |r| r.report.q_fluid_momentum),
    ("imbalance", |r| r.report.imbalance),
    ("wall_time", |r| r.wall_step),
    ("t_neighbors", |r| r.report.neighbors_s),
    ("t_assembly", |r| r.report.ppe.assembly_s),
    ("t_amg_setup", |r| r.report.ppe.setup_s),
    ("t_solve", |r| r.report.ppe.solve_s),
    ("t_halo", |r| r.report.halo_s),
    ("n_through_wall", |r| r.report.through_wall as f64),
    ("n_wall_guard", |r| r.report.wall_guard as f64),
    ("rebalances", |r| r.rebalances as f64),
    ("migrated", |r| r.report.migrated as f64),
    ("rebuilt_lists", |r| {
        f64::from(u8::from(r.report.rebuilt_lists))
    }),
    ("ghost_ratio", |r| r.report.ghost_ratio),
    ("ppe_mallocs", |r| r.report.ppe.mallocs),
    ("rejected_steps", |r| r.retries as f64),
    ("de_projection", |r| r.energy[0]),
    ("de_shift", |r| r.energy[1]),
    ("de_close", |r| r.energy[2]),
    ("de_guard", |r| r.energy[3]),
    ("dk_projection", |r| r.energy[4]),
    ("dk_shift", |r| r.energy[5]),
    ("dk_close", |r| r.energy[6]),
    ("dk_guard", |r| r.energy[7]),
];

/// The column `output.surge_front` adds after [`COLUMNS`] (the probes' columns follow).
pub const SURGE_FRONT: Column = ("front_x", |r| r.front);

fn row_columns(surge_front: bool) -> impl Iterator<Item = &'static Column> {
    COLUMNS.iter().chain(surge_front.then_some(&SURGE_FRONT))
}

/// Series column names, in order, before the probes' columns.
pub fn series_columns(surge_front: bool) -> Vec<String> {
    row_columns(surge_front)
        .map(|(name, _)| name.to_string())
        .collect()
}

/// One series row: the table's values, then the probes'.
pub fn series_row(row: &Row, surge_front: bool, probes: &[f64]) -> Vec<f64> {
    row_columns(surge_front)
        .map(|(_, value)| value(row))
        .chain(probes.iter().copied())
        .collect()
}

/// The series writer on rank 0: a new file, or on a restart the checkpoint's rows, whose columns must
/// be this case's. Collective.
pub(super) fn open_series(
    domain: &Domain,
    case: &Case,
    probes: &Probes,
    opts: &RunOptions,
    saved: Option<(Vec<String>, Vec<Vec<f64>>)>,
) -> Result<Option<SeriesWriter>, SimError> {
    let mut columns = series_columns(case.output.surge_front);
    columns.extend(probes.columns());
    let out = &opts.out_dir;
    on_root(domain, || match saved {
        Some((cols, _)) if cols != columns => Err(CheckpointError::Invalid {
            path: opts
                .restart
                .clone()
                .unwrap_or_default()
                .display()
                .to_string(),
            reason: format!(
                "its series columns [{}] are not this case's [{}]",
                cols.join(","),
                columns.join(",")
            ),
        }
        .into()),
        Some((_, data)) => Ok(SeriesWriter::resume(out, columns, data)?),
        None => Ok(SeriesWriter::create(out, columns)?),
    })
}

impl<'a> Run<'a> {
    /// The step's output, in the io stage: the series row, then a snapshot and a checkpoint when due.
    pub(super) fn output(
        &mut self,
        report: &StepReport,
        (dt, wall_step, front): (f64, f64, f64),
        pose: &Pose,
    ) -> Result<(), SimError> {
        let _io = enter(&Some(self.stages), |s| s.io);
        let row_due = self
            .clock
            .step
            .is_multiple_of(self.case.output.series_every as u64);
        for (sum, de) in self.energy_since_row.iter_mut().zip(report.energy_change) {
            *sum += de;
        }
        // Collective (every rank evaluates), only on the steps that write a row.
        let probe_values = match self.fluid.as_ref() {
            Some(f) if row_due && !self.probes.is_empty() => {
                self.probes.evaluate(&self.domain, &f.p, pose)
            }
            _ => self.probes.dry(),
        };
        let row = Row {
            t: self.clock.t,
            dt,
            wall_step,
            rebalances: self.balancer.count,
            retries: self.retries_this_step,
            front,
            report,
            sample: &self.sample,
            energy: self.energy_since_row,
        };
        if row_due {
            self.energy_since_row = [0.0; 8];
        }
        let surge_front = self.case.output.surge_front;
        let series = &mut self.series;
        on_root(&self.domain, || match series {
            Some(s) if row_due => Ok(s.push(&series_row(&row, surge_front, &probe_values))?),
            _ => Ok(()),
        })?;
        let (t, step) = (self.clock.t, self.clock.step);
        let snap_dt = self.case.output.snapshot_interval;
        if let Some(f) = self.fluid.as_ref() {
            if snap_dt > 0.0 && t >= self.clock.next_snapshot - 1e-9 {
                let c = &mut self.clock;
                write_snapshot(
                    &self.domain,
                    f,
                    &self.opts.out_dir,
                    &self.case.output,
                    t,
                    step,
                    &mut c.xdmf,
                )?;
                c.next_snapshot += snap_dt;
            }
        }
        let ck_dt = self.case.output.checkpoint_interval;
        if ck_dt > 0.0 && t >= self.clock.next_checkpoint - 1e-9 {
            self.clock.next_checkpoint += ck_dt;
            self.write_checkpoint()?;
        }
        Ok(())
    }

    /// A checkpoint of the state now with every series row so far. Collective.
    pub(super) fn write_checkpoint(&mut self) -> Result<(), SimError> {
        let state = self.state(&self.clock.xdmf);
        let rows = self.series.as_ref().map_or(0, |s| s.len());
        self.checkpoint_of(&state, rows)?;
        self.last_checkpoint = Some((self.clock.step, self.clock.t));
        Ok(())
    }

    /// A checkpoint of the fluid's particles with `state` and the first `rows` series rows. Collective.
    pub(super) fn checkpoint_of(&self, state: &RunState, rows: usize) -> Result<(), SimError> {
        let series = self.series.as_ref().map(|s| (s.columns(), s.data()));
        checkpoint::write(
            &self.domain,
            &self.ck_path(),
            self.case,
            state,
            self.fluid.as_ref().map(|f| &f.p),
            self.fluid.as_ref().and_then(|f| f.list_reference()),
            series,
            rows,
        )?;
        Ok(())
    }
}

/// Writes fluid and wall particles (dummies are left out: they only complete the number density), the
/// fields `output.fields` holds, as the next snapshot of `xdmf`.
pub(super) fn write_snapshot(
    domain: &Domain,
    f: &Fluid,
    dir: &Path,
    o: &OutputSpec,
    t: f64,
    step: u64,
    xdmf: &mut Vec<XdmfEntry>,
) -> Result<(), SimError> {
    let index = xdmf.len();
    let dim = f.params.dim;
    let p = &f.p;
    let sel: Vec<usize> = (0..p.n_owned)
        .filter(|&i| p.kind[i] != Kind::Dummy)
        .collect();
    let mut position = Vec::with_capacity(sel.len() * dim);
    for &i in &sel {
        position.extend_from_slice(&p.pos[i].as_slice()[..dim]);
    }
    // Only the fields `output.fields` holds are gathered.
    let velocity: Option<Vec<f64>> = o.holds("velocity").then(|| {
        let mut v = Vec::with_capacity(sel.len() * dim);
        for &i in &sel {
            v.extend_from_slice(&p.vel[i].as_slice()[..dim]);
        }
        v
    });
    let get = |v: &Vec<f64>, i: usize| v.get(i).copied().unwrap_or(0.0);
    let pressure: Option<Vec<f64>> = o
        .holds("pressure")
        .then(|| sel.iter().map(|&i| p.pressure[i]).collect());
    let nd: Option<Vec<f64>> = o
        .holds("number_density")
        .then(|| sel.iter().map(|&i| get(&f.number_density, i)).collect());
    let kind: Vec<u8> = sel.iter().map(|&i| p.kind[i] as u8).collect();
    let fs: Option<Vec<u8>> = o.holds("free_surface").then(|| {
        sel.iter()
            .map(|&i| f.surface.get(i).copied().unwrap_or(false) as u8)
            .collect()
    });
    let id: Vec<u64> = sel.iter().map(|&i| p.id[i]).collect();
    let sps = f.params.sps_cs.is_some();
    let nu_t: Vec<f64> = if sps {
        sel.iter().map(|&i| get(&f.nu_t, i)).collect()
    } else {
        Vec::new()
    };
    let path = io::snapshot::snapshot_path(dir, index);
    io::write_snapshot(
        domain.comm(),
        &path,
        &SnapshotData {
            time_s: t,
            step,
            dim,
            position: &position,
            velocity: velocity.as_deref(),
            pressure: pressure.as_deref(),
            number_density: nd.as_deref(),
            kind: &kind,
            free_surface: fs.as_deref(),
            id: &id,
            eddy_viscosity: sps.then_some(nu_t.as_slice()),
        },
    )?;
    let total = domain.sum_u64(sel.len() as u64);
    xdmf.push(XdmfEntry {
        file_name: io::snapshot::snapshot_file_name(index),
        time_s: t,
        n_particles: total,
        dim,
        eddy_viscosity: sps,
        omitted: o.omitted_fields(),
    });
    // Rewritten (atomically) after every snapshot, so an interrupted run still has a valid index of its
    // complete snapshots, marked incomplete until the run is done.
    on_root(domain, || Ok(io::write_xdmf_status(dir, xdmf, false)?))?;
    Ok(())
}
