//! The run driver: case -> particles -> step -> PPE -> coupling -> output.

use crate::balance::{BalanceError, Balancer};
use crate::case::{Case, DtPolicy};
use crate::domain::Domain;
use crate::excitation::ExcitationError;
use crate::geometry::{Pose, Vec3};
use crate::io::{self, IoError, SeriesWriter, SnapshotData, XdmfEntry};
use crate::motion::{Motion, MotionSample};
use crate::particles::{build_lattice, Kind};
use crate::petsc::Petsc;
use crate::ppe::{PpeError, PpeSolver};
use crate::probes::Probes;
use crate::progress::{self, Progress};
use crate::stages::{enter, Stages};
use crate::step::{Fluid, FluidParams, StepError, StepReport};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{0}")]
    Excitation(#[from] ExcitationError),
    #[error("output: {0}")]
    Io(#[from] IoError),
    #[error("PPE setup: {0}")]
    Ppe(#[from] PpeError),
    #[error("step {step}, t = {time:.6} s: {source}")]
    Step {
        step: u64,
        time: f64,
        #[source]
        source: StepError,
    },
    #[error(transparent)]
    Balance(#[from] BalanceError),
    #[error("output directory {dir}: {reason}")]
    OutputDir { dir: String, reason: String },
}

/// Series columns, in order. The README documents each one.
pub fn series_columns(surge_front: bool) -> Vec<String> {
    let mut c: Vec<&str> = vec![
        "t",
        "dt",
        "ppe_iterations",
        "ppe_residual",
        "ppe_unknowns",
        "max_speed",
        "n_fluid",
        "n_wall",
        "n_surface",
        "kinetic_energy",
        "potential_energy",
        "phi",
        "phi_dot",
        "phi_ddot",
        "xi",
        "xi_dot",
        "q_fluid",
        "q_excitation",
        "q_damp",
        "fluid_x_c",
        "q_fluid_momentum",
        "imbalance",
        "wall_time",
        "t_neighbors",
        "t_assembly",
        "t_amg_setup",
        "t_solve",
        "t_halo",
        "rebalances",
        "migrated",
        "ghost_ratio",
        "ppe_mallocs",
    ];
    if surge_front {
        c.push("front_x");
    }
    c.into_iter().map(String::from).collect()
}

#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    pub steps: u64,
    pub end_time: f64,
    pub wall_s: f64,
    pub out_dir: PathBuf,
    pub snapshots: usize,
    pub n_fluid: u64,
    /// Mean per-step seconds of each phase (rank 0).
    pub mean_neighbors_s: f64,
    pub mean_assembly_s: f64,
    pub mean_setup_s: f64,
    pub mean_solve_s: f64,
    pub mean_halo_s: f64,
    pub mean_step_s: f64,
    pub mean_iterations: f64,
    /// Steps whose PPE matrix refilled the previous one (same sparsity on every rank).
    pub pattern_reused: u64,
}

pub struct RunOptions {
    pub out_dir: PathBuf,
    pub quiet: bool,
    /// Stop after this many steps (benchmarks); None runs to the end time.
    pub max_steps: Option<u64>,
}

/// Runs a case to its end time. Collective: every rank calls it with the same case.
pub fn run(
    petsc: &Petsc,
    world: &mpi::topology::SimpleCommunicator,
    case: &Case,
    opts: &RunOptions,
) -> Result<RunSummary, SimError> {
    use mpi::traits::Communicator;
    let wall0 = Instant::now();
    let dim = case.dimension();
    let l0 = case.numerics.l0;
    let center = Vec3::new(0.5 * case.tank.length, case.tank.axis_height, 0.0);
    let mut domain = Domain::new(world.duplicate(), -8.0 * l0, case.tank.length + 8.0 * l0);
    let root = domain.rank() == 0;
    let mut balancer = Balancer::new(&case.domain, &case.file, &mut domain)?;
    let stages = Stages::register(petsc).map_err(PpeError::from)?;

    // Output directory: rank 0 creates it; every rank learns whether it worked.
    let out = &opts.out_dir;
    let mkdir = if root {
        std::fs::create_dir_all(out)
            .and_then(|_| {
                let probe = out.join(".write_test");
                std::fs::write(&probe, b"ok")?;
                std::fs::remove_file(probe)
            })
            .err()
            .map(|e| e.to_string())
    } else {
        None
    };
    if domain.any(mkdir.is_some()) {
        return Err(SimError::OutputDir {
            dir: out.display().to_string(),
            reason: mkdir.unwrap_or_else(|| "rank 0 could not create it".into()),
        });
    }

    let mut motion = Motion::from_case(case)?;
    let mut sample = motion.sample_at(0.0);
    let mut pose = Pose::new(sample.phi, sample.phi_dot, center);

    let mut fluid: Option<Fluid> = None;
    if case.has_fluid() {
        let params = FluidParams::from_case(case);
        let (mut particles, layers) = build_lattice(case, &pose);
        domain.distribute(&mut particles);
        let ppe = PpeSolver::new(petsc, domain.comm(), &case.solver, dim)?;
        let mut f = Fluid::new(params, case, particles, layers, ppe);
        f.set_stages(stages);
        // -mps_reorder_every K sorts the owned particles by cell every K steps. Off by default: the
        // lattice order is already cell-local and sorting measured slower (README "fast step").
        f.skip_far_walls = !petsc
            .has_option("-mps_no_scene_skip")
            .map_err(PpeError::from)?;
        if let Some(k) = petsc
            .option_value("-mps_reorder_every")
            .map_err(PpeError::from)?
        {
            f.reorder_every = k.parse().unwrap_or(0);
        }
        // The level in the world frame: the highest fluid particle centre plus l0/2.
        let top =
            f.p.pos
                .iter()
                .zip(&f.p.kind)
                .filter(|(_, k)| **k == Kind::Fluid)
                .map(|(p, _)| p.y)
                .fold(f64::NEG_INFINITY, f64::max);
        let level = domain.max_f64(top) + 0.5 * l0;
        f.set_hydrostatic_pressure(level);
        fluid = Some(f);
    }

    let probes = Probes::from_case(case, fluid.as_ref().map_or(0.0, |f| f.lap.re));
    let mut columns = series_columns(case.output.surge_front);
    columns.extend(probes.columns());
    let mut series = if root {
        Some(SeriesWriter::create(out, columns.clone())?)
    } else {
        None
    };

    let mut t = 0.0;
    let mut step: u64 = 0;
    let mut q_fluid = 0.0;
    let mut xdmf: Vec<XdmfEntry> = Vec::new();
    let mut next_snapshot = 0.0;
    let snap_dt = case.output.snapshot_interval;
    let mut sums = StepReport::default();
    let mut sum_wall = 0.0;
    let end = case.numerics.end_time;
    let dt_bound = motion.dt_bound();
    let mut progress = Progress::new(root && !opts.quiet, end);
    let mut n_fluid = 0;
    let mut pending_motion = [0.0; MotionSample::LEN];
    let mut last_imbalance = 1.0;
    let mut dt_controller = DtController::default();

    if let Some(f) = fluid.as_ref() {
        if snap_dt > 0.0 {
            write_snapshot(&domain, f, out, xdmf.len(), t, step, &mut xdmf)?;
            next_snapshot += snap_dt;
        }
    }

    while t < end - 1e-12 && opts.max_steps.is_none_or(|m| step < m) {
        let step_t0 = Instant::now();
        // Time step from the policy, the same on every rank.
        let mut dt = case.numerics.dt;
        if case.numerics.dt_policy == DtPolicy::Cfl {
            dt = dt_controller.next(case, dt_bound, step, t)?;
            dt_controller.last_dt = dt;
        }
        dt = dt.min(end - t).max(1e-12);

        // Rank 0 integrates the roll equation; the pose is broadcast to all ranks.
        let ode = enter(&Some(stages), |s| s.ode);
        if root {
            pending_motion = motion.advance(t, dt, q_fluid).to_array();
        }
        domain.broadcast_f64s(0, &mut pending_motion);
        drop(ode);
        sample = MotionSample::from_array(&pending_motion);
        let pose_new = Pose::new(sample.phi, sample.phi_dot, center);

        let mut report = StepReport::default();
        let mut front = f64::NAN;
        if let Some(f) = fluid.as_mut() {
            // The imbalance is the last step's global value, so all ranks take the same branch.
            if balancer.due(step, last_imbalance, domain.size()) {
                f.rebalance(&mut domain).map_err(|e| SimError::Step {
                    step,
                    time: t,
                    source: e.into(),
                })?;
                balancer.count += 1;
            }
            report = f
                .step(&mut domain, dt, &pose_new, step, t)
                .map_err(|source| SimError::Step {
                    step,
                    time: t,
                    source,
                })?;
            q_fluid = report.q_fluid;
            last_imbalance = report.imbalance;
            dt_controller.observe(report.max_speed, report.max_accel);
            n_fluid = report.fluid;
            if case.output.surge_front {
                front = f.front_x(&domain, &pose_new);
            }
        }
        pose = pose_new;
        t += dt;
        step += 1;
        let wall_step = step_t0.elapsed().as_secs_f64();
        accumulate(&mut sums, &report);
        sum_wall += wall_step;

        let io = enter(&Some(stages), |s| s.io);
        let row_due = step.is_multiple_of(case.output.series_every as u64);
        // Collective (every rank evaluates), only on the steps that write a row.
        let probe_values = match fluid.as_ref() {
            Some(f) if row_due && !probes.is_empty() => probes.evaluate(&domain, &f.p, &pose_new),
            _ => probes.dry(),
        };
        if let Some(s) = series.as_mut() {
            if row_due {
                let mut row = vec![
                    t,
                    dt,
                    report.ppe.iterations as f64,
                    report.ppe.residual,
                    report.unknowns as f64,
                    report.max_speed,
                    report.fluid as f64,
                    report.wall as f64,
                    report.surface as f64,
                    report.kinetic_energy,
                    report.potential_energy,
                    sample.phi,
                    sample.phi_dot,
                    sample.phi_ddot,
                    sample.xi,
                    sample.xi_dot,
                    report.q_fluid,
                    sample.q_excitation,
                    sample.q_damp,
                    report.fluid_x_c,
                    report.q_fluid_momentum,
                    report.imbalance,
                    wall_step,
                    report.neighbors_s,
                    report.ppe.assembly_s,
                    report.ppe.setup_s,
                    report.ppe.solve_s,
                    report.halo_s,
                    balancer.count as f64,
                    report.migrated as f64,
                    report.ghost_ratio,
                    report.ppe.mallocs,
                ];
                if case.output.surge_front {
                    row.push(front);
                }
                row.extend_from_slice(&probe_values);
                s.push(&row)?;
            }
        }
        if let Some(f) = fluid.as_ref() {
            if snap_dt > 0.0 && t >= next_snapshot - 1e-9 {
                write_snapshot(&domain, f, out, xdmf.len(), t, step, &mut xdmf)?;
                next_snapshot += snap_dt;
            }
        }
        drop(io);
        progress.update(progress::Sample {
            t,
            step,
            ppe_iterations: report.ppe.iterations,
            phi: sample.phi,
        });
    }
    progress.finish();
    let _ = pose;

    if let Some(s) = series {
        s.finish()?;
    }
    let n = step.max(1) as f64;
    Ok(RunSummary {
        steps: step,
        end_time: t,
        wall_s: wall0.elapsed().as_secs_f64(),
        out_dir: out.clone(),
        snapshots: xdmf.len(),
        n_fluid,
        mean_neighbors_s: sums.neighbors_s / n,
        mean_assembly_s: sums.ppe.assembly_s / n,
        mean_setup_s: sums.ppe.setup_s / n,
        mean_solve_s: sums.ppe.solve_s / n,
        mean_halo_s: sums.halo_s / n,
        mean_step_s: sum_wall / n,
        mean_iterations: sums.ppe.iterations as f64 / n,
        pattern_reused: fluid.as_ref().map_or(0, |f| f.ppe_pattern_reused()),
    })
}

fn accumulate(sum: &mut StepReport, r: &StepReport) {
    sum.neighbors_s += r.neighbors_s;
    sum.halo_s += r.halo_s;
    sum.operators_s += r.operators_s;
    sum.ppe.assembly_s += r.ppe.assembly_s;
    sum.ppe.setup_s += r.ppe.setup_s;
    sum.ppe.solve_s += r.ppe.solve_s;
    sum.ppe.iterations += r.ppe.iterations;
}

/// The CFL policy: dt = min(cfl l0 / v_max, 0.25 sqrt(l0 / a_max), 0.25 l0^2 / nu, the roll-ODE bound,
/// dt_max, 1.1 x the last dt), from the last step's maxima (identical on every rank: they are reduced in the step).
#[derive(Debug, Clone, Copy, Default)]
pub struct DtController {
    pub v_max: f64,
    pub a_max: f64,
    /// The last step taken; dt grows by at most 10% a step from the case's dt, so the start and the
    /// recovery after an impact are not taken in one jump.
    pub last_dt: f64,
}

impl DtController {
    pub fn observe(&mut self, v_max: f64, a_max: f64) {
        self.v_max = v_max;
        self.a_max = a_max;
    }

    pub fn next(&self, case: &Case, ode_bound: f64, step: u64, t: f64) -> Result<f64, SimError> {
        let l0 = case.numerics.l0;
        let bound = |num: f64, den: f64| if den > 0.0 { num / den } else { f64::INFINITY };
        let cfl = bound(case.numerics.cfl * l0, self.v_max);
        let force = 0.25 * bound(l0, self.a_max).sqrt();
        let visc = bound(0.25 * l0 * l0, case.fluid.kinematic_viscosity);
        let grow = if self.last_dt > 0.0 {
            1.1 * self.last_dt
        } else {
            case.numerics.dt
        };
        let dt = cfl
            .min(force)
            .min(visc)
            .min(ode_bound)
            .min(case.dt_max())
            .min(grow);
        if dt < case.numerics.dt_min {
            return Err(SimError::Step {
                step,
                time: t,
                source: StepError::Remote(format!(
                    "dt collapse: the step bound {dt:.3e} s is below numerics.dt_min = {:.3e} s \
                     (v_max {:.3} m/s, a_max {:.3} m/s2)",
                    case.numerics.dt_min, self.v_max, self.a_max
                )),
            });
        }
        Ok(dt)
    }
}

/// Writes fluid and wall particles (dummies are left out: they only complete the number density).
fn write_snapshot(
    domain: &Domain,
    f: &Fluid,
    dir: &Path,
    index: usize,
    t: f64,
    step: u64,
    xdmf: &mut Vec<XdmfEntry>,
) -> Result<(), SimError> {
    let dim = f.params.dim;
    let p = &f.p;
    let sel: Vec<usize> = (0..p.n_owned)
        .filter(|&i| p.kind[i] != Kind::Dummy)
        .collect();
    let mut position = Vec::with_capacity(sel.len() * dim);
    let mut velocity = Vec::with_capacity(sel.len() * dim);
    for &i in &sel {
        position.extend_from_slice(&p.pos[i].as_slice()[..dim]);
        velocity.extend_from_slice(&p.vel[i].as_slice()[..dim]);
    }
    let get = |v: &Vec<f64>, i: usize| v.get(i).copied().unwrap_or(0.0);
    let pressure: Vec<f64> = sel.iter().map(|&i| p.pressure[i]).collect();
    let nd: Vec<f64> = sel.iter().map(|&i| get(&f.number_density, i)).collect();
    let kind: Vec<u8> = sel.iter().map(|&i| p.kind[i] as u8).collect();
    let fs: Vec<u8> = sel
        .iter()
        .map(|&i| f.surface.get(i).copied().unwrap_or(false) as u8)
        .collect();
    let id: Vec<u64> = sel.iter().map(|&i| p.id[i]).collect();
    let path = io::snapshot::snapshot_path(dir, index);
    io::write_snapshot(
        domain.comm(),
        &path,
        &SnapshotData {
            time_s: t,
            step,
            dim,
            position: &position,
            velocity: &velocity,
            pressure: &pressure,
            number_density: &nd,
            kind: &kind,
            free_surface: &fs,
            id: &id,
        },
    )?;
    let total = domain.sum_u64(sel.len() as u64);
    xdmf.push(XdmfEntry {
        file_name: io::snapshot::snapshot_file_name(index),
        time_s: t,
        n_particles: total,
        dim,
    });
    // Rewritten (atomically) after every snapshot, so an interrupted run still has a valid index of its
    // complete snapshots. Only rank 0 writes; all ranks agree on the outcome so none is left waiting.
    let local = if domain.rank() == 0 {
        io::write_xdmf(dir, xdmf).err()
    } else {
        None
    };
    if domain.any(local.is_some()) {
        return Err(match local {
            Some(e) => SimError::Io(e),
            None => SimError::OutputDir {
                dir: dir.display().to_string(),
                reason: "rank 0 could not write the XDMF index".into(),
            },
        });
    }
    Ok(())
}
