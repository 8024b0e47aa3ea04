//! The run driver: a case run to its end time, collectively on every rank.
//!
//! [`run`] has three parts:
//! - set-up ([`Run::set_up`], `app::setup`): the output directory, then case -> particles (or a
//!   checkpoint's) -> domain -> fluid -> motion -> series;
//! - the loop ([`Run::step_loop`]): per step the time step and its retries (`app::timestep`), the pose
//!   (the roll equation on rank 0, broadcast), the fluid step and the moment it puts on the tank;
//! - output ([`Run::output`], `app::output`): the series row (its columns are one table, [`COLUMNS`],
//!   that the header and every row are taken from), snapshots and checkpoints; at the end the status
//!   file ([`Run::finish`]), or after a failure the last good state ([`Run::keep_last_good`]).
//!
//! What only rank 0 does (the output directory, the series, the status) goes through [`on_root`], so
//! a failure there stops every rank with rank 0's message and none is left waiting in a collective.

pub use super::output::{series_columns, series_row, Column, Row, COLUMNS, SURGE_FRONT};
pub use super::timestep::DtController;
use super::timestep::LastGood;
use crate::base::excitation::ExcitationError;
use crate::base::geometry::{Pose, Vec3};
use crate::config::case::Case;
use crate::io::checkpoint::{self, CheckpointError, RunState};
use crate::io::probes::Probes;
use crate::io::progress::{self, Progress};
use crate::io::{self, IoError, RunStatus, SeriesWriter, XdmfEntry};
use crate::mps::fault::{self, Injection};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::balance::{BalanceError, Balancer};
use crate::parallel::domain::Domain;
use crate::solver::petsc::Petsc;
use crate::solver::ppe::PpeError;
use crate::solver::stages::{enter, Stages};
use crate::tank::motion::{Motion, MotionSample};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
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
    #[error("{file}: key `output.directory` (or --out): cannot write the output directory {dir}: {reason}")]
    OutputDir {
        file: String,
        dir: String,
        reason: String,
    },
    #[error("restart: {0}")]
    Checkpoint(#[from] CheckpointError),
    /// `--max-steps` at or below the step a checkpoint resumes from: nothing would run.
    #[error("--max-steps {max_steps}: the checkpoint {checkpoint} is already at step {step}; --max-steps counts from t = 0, so give more than {step}")]
    MaxStepsReached {
        max_steps: u64,
        step: u64,
        checkpoint: String,
    },
    #[error("{0}")]
    Inject(String),
    /// A bad value of an `-mps_*` PETSc option.
    #[error("{0}")]
    Option(String),
    /// A failure of something rank 0 does alone, with its message, on every rank.
    #[error("{0}")]
    Agreed(String),
    /// A run that stopped on an error, with what it kept.
    #[error("{source}\n  kept: {kept}")]
    Stopped {
        #[source]
        source: Box<SimError>,
        kept: String,
    },
    #[error(transparent)]
    Balance(#[from] BalanceError),
}

#[derive(Debug, Clone, Default)]
pub struct RunSummary {
    pub steps: u64,
    /// Steps this process took (fewer than `steps` after a restart).
    pub steps_taken: u64,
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
    /// Stopped by a signal (a checkpoint was written).
    pub interrupted: bool,
    /// The last checkpoint this run wrote.
    pub checkpoint: Option<PathBuf>,
    /// Steps whose PPE matrix refilled the previous one (same sparsity on every rank).
    pub pattern_reused: u64,
    /// Step tries rejected for a Courant violation and taken again with half the dt.
    pub rejected_steps: u64,
    /// Builds of the neighbour lists (in full at a step's start, or alone mid-step) in this run.
    pub list_builds: u64,
}

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub quiet: bool,
    /// Stop after this many steps in all (benchmarks); None runs to the end time.
    pub max_steps: Option<u64>,
    /// Resume from this checkpoint.
    pub restart: Option<PathBuf>,
    /// Set by a signal handler: the ranks agree on it every step, write a checkpoint and stop.
    pub stop: Option<Arc<AtomicBool>>,
}

/// Why the step loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ending {
    EndTime,
    MaxSteps,
    Signal,
}

/// Where the run is in time, and what else a checkpoint keeps besides the particles and the roll.
#[derive(Debug, Clone)]
pub(super) struct Clock {
    pub(super) t: f64,
    pub(super) step: u64,
    pub(super) q_fluid: f64,
    pub(super) next_snapshot: f64,
    pub(super) next_checkpoint: f64,
    pub(super) xdmf: Vec<XdmfEntry>,
    pub(super) dt_controller: DtController,
    /// The last step's global imbalance, so all ranks take the same rebalancing branch.
    pub(super) last_imbalance: f64,
}

impl Clock {
    pub(super) fn start(case: &Case) -> Clock {
        Clock {
            t: 0.0,
            step: 0,
            q_fluid: 0.0,
            next_snapshot: 0.0,
            next_checkpoint: case.output.checkpoint_interval,
            xdmf: Vec::new(),
            dt_controller: DtController::default(),
            last_imbalance: 1.0,
        }
    }

    pub(super) fn restored(s: RunState) -> Clock {
        Clock {
            t: s.t,
            step: s.step,
            q_fluid: s.q_fluid,
            next_snapshot: s.next_snapshot,
            next_checkpoint: s.next_checkpoint,
            xdmf: s.xdmf,
            dt_controller: DtController::from_array(s.dt_controller),
            last_imbalance: s.balance[1],
        }
    }
}

/// Everything a run carries from step to step.
pub(super) struct Run<'a> {
    pub(super) case: &'a Case,
    pub(super) opts: &'a RunOptions,
    pub(super) domain: Domain,
    pub(super) balancer: Balancer,
    pub(super) stages: Stages,
    pub(super) inject: Option<Injection>,
    pub(super) motion: Motion,
    /// The roll axis.
    pub(super) center: Vec3,
    /// The motion after the last step.
    pub(super) sample: MotionSample,
    pub(super) fluid: Option<Fluid<'a>>,
    pub(super) probes: Probes,
    /// Rank 0 only.
    pub(super) series: Option<SeriesWriter>,
    pub(super) clock: Clock,
    pub(super) last_good: LastGood,
    pub(super) last_checkpoint: Option<(u64, f64)>,
    pub(super) sums: StepReport,
    pub(super) sum_wall: f64,
    /// The step this process started from (not 0 after a restart): the means are over the steps taken.
    pub(super) first_step: u64,
    pub(super) n_fluid: u64,
    /// Step tries rejected so far, and in the step in progress.
    pub(super) rejected_steps: u64,
    pub(super) retries_this_step: u64,
    /// The fluid's energy change by phase over the steps since the last series row, J.
    pub(super) energy_since_row: [f64; 8],
}

/// Runs a case to its end time. Collective: every rank calls it with the same case.
pub fn run<'p>(
    petsc: &'p Petsc<'p>,
    world: &mpi::topology::SimpleCommunicator,
    case: &'p Case,
    opts: &'p RunOptions,
) -> Result<RunSummary, SimError> {
    let wall0 = Instant::now();
    let mut r = Run::set_up(petsc, world, case, opts)?;
    let origin = progress::Sample {
        t: r.clock.t,
        step: r.clock.step,
        ..progress::Sample::default()
    };
    let mut progress = Progress::new(
        r.domain.rank() == 0 && !opts.quiet,
        case.numerics.end_time,
        origin,
    );
    let outcome = r.step_loop(&mut progress);
    progress.finish();
    match outcome {
        Ok(ending) => r.finish(ending, wall0),
        Err(e) => Err(r.keep_last_good(e)),
    }
}

/// Runs `f` on rank 0 alone and makes its failure every rank's error, with rank 0's message, so no rank
/// goes on into a collective the others never reach. Some(value) on rank 0, None elsewhere. Collective.
pub(super) fn on_root<T>(
    domain: &Domain,
    f: impl FnOnce() -> Result<T, SimError>,
) -> Result<Option<T>, SimError> {
    let (value, failure) = match (domain.rank() == 0).then(f) {
        Some(Ok(v)) => (Some(v), None),
        Some(Err(e)) => (None, Some(e.to_string())),
        None => (None, None),
    };
    match fault::agree_message(domain, failure) {
        Some((_, message)) => Err(SimError::Agreed(message)),
        None => Ok(value),
    }
}

impl<'a> Run<'a> {
    pub(super) fn ck_path(&self) -> PathBuf {
        self.opts.out_dir.join(checkpoint::CHECKPOINT_NAME)
    }

    /// Everything besides the particles that a restart needs, as of now, with `xdmf` as the index of
    /// snapshots.
    pub(super) fn state(&self, xdmf: &[XdmfEntry]) -> RunState {
        let c = &self.clock;
        RunState {
            t: c.t,
            step: c.step,
            q_fluid: c.q_fluid,
            roll: checkpoint::roll_state(&self.motion),
            next_snapshot: c.next_snapshot,
            next_checkpoint: c.next_checkpoint,
            xdmf: xdmf.to_vec(),
            dt_controller: c.dt_controller.to_array(),
            balance: [self.balancer.count as f64, c.last_imbalance],
        }
    }

    /// Steps until the end time, --max-steps or an agreed signal; an error stops the loop at once.
    fn step_loop(&mut self, progress: &mut Progress) -> Result<Ending, SimError> {
        let end = self.case.numerics.end_time;
        loop {
            if self.clock.t >= end - 1e-12 {
                return Ok(Ending::EndTime);
            }
            if self.opts.max_steps.is_some_and(|m| self.clock.step >= m) {
                return Ok(Ending::MaxSteps);
            }
            let signalled = self
                .opts
                .stop
                .as_ref()
                .is_some_and(|s| s.load(Ordering::Relaxed));
            if self.domain.any(signalled) {
                return Ok(Ending::Signal);
            }
            self.keep_state_before_step();
            let step_t0 = Instant::now();
            let (dt, pose_new, report, front) = self.step_with_retries()?;
            self.clock.t += dt;
            self.clock.step += 1;
            let wall_step = step_t0.elapsed().as_secs_f64();
            accumulate(&mut self.sums, &report);
            self.sum_wall += wall_step;
            self.output(&report, (dt, wall_step, front), &pose_new)?;
            progress.update(progress::Sample {
                t: self.clock.t,
                step: self.clock.step,
                ppe_iterations: report.ppe.iterations,
                phi: self.sample.phi,
            });
        }
    }

    /// Rank 0 integrates the roll equation over dt; the motion is broadcast to all ranks. Returns the
    /// tank's pose before and after.
    pub(super) fn advance_pose(&mut self, dt: f64) -> (Pose, Pose) {
        let ode = enter(&Some(self.stages), |s| s.ode);
        let mut m = [0.0; MotionSample::LEN];
        if self.domain.rank() == 0 {
            m = self
                .motion
                .advance(self.clock.t, dt, self.clock.q_fluid)
                .to_array();
        }
        self.domain.broadcast_f64s(0, &mut m);
        drop(ode);
        let pose_old = Pose::new(self.sample.phi, self.sample.phi_dot, self.center);
        self.sample = MotionSample::from_array(&m);
        let pose_new = Pose::new(self.sample.phi, self.sample.phi_dot, self.center);
        (pose_old, pose_new)
    }

    /// The fluid step (after a rebalance when due) and the coupling it feeds back: the moment on the
    /// tank, the imbalance and the speeds the next dt is bounded by. Returns the step's report and the
    /// surge front (NaN when not asked for or without fluid).
    pub(super) fn fluid_step(
        &mut self,
        dt: f64,
        pose_old: &Pose,
        pose_new: &Pose,
    ) -> Result<(StepReport, f64), SimError> {
        let (step, time) = (self.clock.step, self.clock.t);
        let at = |source: StepError| SimError::Step { step, time, source };
        let Some(f) = self.fluid.as_mut() else {
            return Ok((StepReport::default(), f64::NAN));
        };
        // The imbalance is the last step's global value, so all ranks take the same branch.
        if self
            .balancer
            .due(step, self.clock.last_imbalance, self.domain.size())
        {
            f.rebalance(&mut self.domain).map_err(|e| at(e.into()))?;
            self.balancer.count += 1;
        }
        let report = f
            .step(&mut self.domain, dt, pose_old, pose_new, step, time)
            .map_err(at)?;
        self.clock.q_fluid = report.q_fluid;
        self.clock.last_imbalance = report.imbalance;
        self.clock
            .dt_controller
            .observe(report.max_speed, report.max_accel);
        self.n_fluid = report.fluid;
        let front = if self.case.output.surge_front {
            f.front_x(&self.domain, pose_new)
        } else {
            f64::NAN
        };
        Ok((report, front))
    }

    /// The end of a run that did not fail: a checkpoint if it stopped early or was asked for, the
    /// series and the XDMF index marked complete or not, the status file. Collective.
    fn finish(mut self, ending: Ending, wall0: Instant) -> Result<RunSummary, SimError> {
        // A run that stops early always leaves a checkpoint to go on from; one that ends does if asked.
        if ending != Ending::EndTime || self.case.output.checkpoint_interval > 0.0 {
            self.write_checkpoint()?;
        }
        let (step, t) = (self.clock.step, self.clock.t);
        let ck_path = self.ck_path();
        let ck_text = self.last_checkpoint.map(|_| ck_path.display().to_string());
        let (state, complete, note) = match ending {
            Ending::EndTime => ("complete", true, "end time reached".to_string()),
            Ending::MaxSteps => ("stopped", true, format!("stopped at --max-steps {step}")),
            Ending::Signal => (
                "interrupted",
                false,
                format!(
                    "interrupted by a signal at step {step}, t = {t:.6} s; restart with --restart {}",
                    ck_path.display()
                ),
            ),
        };
        let (out, xdmf, series) = (&self.opts.out_dir, &self.clock.xdmf, self.series.take());
        on_root(&self.domain, || {
            if let Some(s) = series {
                s.finish_with_status(complete, note.as_str())?;
            }
            if !xdmf.is_empty() {
                io::write_xdmf_status(out, xdmf, complete)?;
            }
            Ok(io::write_status(
                out,
                &status(state, step, t, &note, ck_text.as_deref()),
            )?)
        })?;
        Ok(self.summary(ending, wall0))
    }

    fn summary(&self, ending: Ending, wall0: Instant) -> RunSummary {
        let n = (self.clock.step - self.first_step).max(1) as f64;
        let s = &self.sums;
        RunSummary {
            steps: self.clock.step,
            steps_taken: self.clock.step - self.first_step,
            end_time: self.clock.t,
            wall_s: wall0.elapsed().as_secs_f64(),
            out_dir: self.opts.out_dir.clone(),
            snapshots: self.clock.xdmf.len(),
            n_fluid: self.n_fluid,
            mean_neighbors_s: s.neighbors_s / n,
            mean_assembly_s: s.ppe.assembly_s / n,
            mean_setup_s: s.ppe.setup_s / n,
            mean_solve_s: s.ppe.solve_s / n,
            mean_halo_s: s.halo_s / n,
            mean_step_s: self.sum_wall / n,
            mean_iterations: s.ppe.iterations as f64 / n,
            interrupted: ending == Ending::Signal,
            checkpoint: self.last_checkpoint.map(|_| self.ck_path()),
            pattern_reused: self.fluid.as_ref().map_or(0, |f| f.ppe_pattern_reused()),
            rejected_steps: self.rejected_steps,
            list_builds: self
                .fluid
                .as_ref()
                .map_or(0, |f| f.verlet.full_rebuilds + f.verlet.list_rebuilds),
        }
    }

    /// After a failed step, keeps the last good state: a checkpoint of the state before the failed
    /// step, the snapshots written so far, the series up to the last good step marked incomplete.
    /// Returns the error with what was kept. Collective.
    fn keep_last_good(mut self, err: SimError) -> SimError {
        let mut kept = Vec::new();
        let mut good = std::mem::take(&mut self.last_good);
        if let Some(f) = self.fluid.as_mut() {
            f.p = std::mem::take(&mut good.particles);
            f.invalidate_lists();
        }
        good.state.xdmf = self.clock.xdmf.clone();
        let ck_path = self.ck_path();
        match self.checkpoint_of(&good.state, good.series_rows) {
            Ok(()) => kept.push(format!(
                "checkpoint {} of the last good state (step {}, t = {:.6} s)",
                ck_path.display(),
                good.state.step,
                good.state.t
            )),
            Err(e) => kept.push(format!("no checkpoint ({e})")),
        }
        let out = &self.opts.out_dir;
        if let Some(x) = self.clock.xdmf.last() {
            kept.push(format!(
                "last snapshot {} (t = {:.6} s)",
                out.join(&x.file_name).display(),
                x.time_s
            ));
        }
        kept.push(format!(
            "series up to step {} in {} (marked incomplete)",
            good.state.step,
            out.join(io::series::CSV_NAME).display()
        ));
        let message = err.to_string();
        if let Some(s) = self.series.take() {
            let _ = s.finish_with_status(false, &format!("failed: {message}"));
        }
        if self.domain.rank() == 0 {
            let _ = io::write_xdmf_status(out, &self.clock.xdmf, false);
            let ck = ck_path.display().to_string();
            let st = status("failed", good.state.step, good.state.t, &message, Some(&ck));
            let _ = io::write_status(out, &st);
        }
        SimError::Stopped {
            source: Box::new(err),
            kept: kept.join("; "),
        }
    }
}

pub(super) fn status(
    state: &str,
    step: u64,
    time: f64,
    message: &str,
    checkpoint: Option<&str>,
) -> RunStatus {
    RunStatus {
        state: state.into(),
        step,
        time,
        message: message.into(),
        checkpoint: checkpoint.unwrap_or_default().into(),
    }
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
