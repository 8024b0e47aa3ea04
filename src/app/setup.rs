//! A run's set-up: the output directory, then case -> particles (or a checkpoint's) -> domain ->
//! fluid -> motion -> series. A fresh and a restarted run configure their fluid with the same function
//! ([`configure_fluid`]: fault hook, `-log_view` stages, `-mps_*` options).

use super::output::{open_series, write_snapshot};
use super::sim::{on_root, status, Clock, Run, RunOptions, SimError};
use super::timestep::LastGood;
use crate::base::geometry::Pose;
use crate::config::case::{Case, InitialPressure};
use crate::io;
use crate::io::checkpoint;
use crate::io::probes::Probes;
use crate::mps::fault::Injection;
use crate::mps::step::{Fluid, FluidParams, StepReport};
use crate::mps::verlet::ListReference;
use crate::parallel::balance::Balancer;
use crate::parallel::domain::Domain;
use crate::particles::{build_lattice, BoundaryLayers, Kind, Particles};
use crate::solver::petsc::Petsc;
use crate::solver::ppe::{PpeError, PpeSolver};
use crate::solver::stages::Stages;
use crate::tank::motion::Motion;
use std::path::Path;

/// Rank 0 creates the output directory and checks that it can write there. Collective.
fn prepare_output_dir(domain: &Domain, case: &Case, out: &Path) -> Result<(), SimError> {
    on_root(domain, || {
        std::fs::create_dir_all(out)
            .and_then(|_| {
                let probe = out.join(".write_test");
                std::fs::write(&probe, b"ok")?;
                std::fs::remove_file(probe)
            })
            .map_err(|e| SimError::OutputDir {
                file: case.file.clone(),
                dir: out.display().to_string(),
                reason: e.to_string(),
            })
    })?;
    Ok(())
}

/// Puts a checkpoint's slab bounds, roll state and rebalance count back.
fn resume(
    domain: &mut Domain,
    motion: &mut Motion,
    balancer: &mut Balancer,
    r: &checkpoint::Restored,
) -> Result<(), SimError> {
    if let Some(b) = &r.bounds {
        domain.set_bounds(b).map_err(|e| SimError::Step {
            step: r.state.step,
            time: r.state.t,
            source: e.into(),
        })?;
    }
    if let Some(s) = r.state.roll {
        checkpoint::restore_roll(motion, s);
    }
    balancer.count = r.state.balance[0] as u64;
    Ok(())
}

/// What a fresh and a restarted run set alike on their fluid: the test-only fault hook, the PETSc log
/// stages (so `-log_view` breaks the step down by phase) and the `-mps_*` options.
fn configure_fluid(
    f: &mut Fluid,
    petsc: &Petsc,
    stages: Stages,
    inject: Option<Injection>,
) -> Result<(), SimError> {
    f.inject = inject;
    f.set_stages(stages);
    // -mps_no_scene_skip keeps far walls in the lists and the PPE, to measure what leaving them out saves.
    f.skip_far_walls = !petsc
        .has_option("-mps_no_scene_skip")
        .map_err(PpeError::from)?;
    // -mps_reorder_every K sorts the owned particles by cell every K steps. Off by default: the
    // lattice order is already cell-local and sorting measured slower (docs/performance.md).
    if let Some(k) = petsc
        .option_value("-mps_reorder_every")
        .map_err(PpeError::from)?
    {
        f.reorder_every = k.parse().map_err(|_| {
            SimError::Option(format!(
                "-mps_reorder_every {k}: expected a non-negative integer (steps)"
            ))
        })?;
    }
    Ok(())
}

/// The fluid of a fresh run (the lattice, distributed, at hydrostatic pressure) or of a restart (the
/// checkpoint's particles as they were), configured alike; None for an empty tank. Collective.
fn make_fluid<'p>(
    petsc: &'p Petsc<'p>,
    domain: &mut Domain,
    case: &Case,
    pose: &Pose,
    restored: Option<(Particles, Option<ListReference>)>,
    (stages, inject): (Stages, Option<Injection>),
) -> Result<Option<Fluid<'p>>, SimError> {
    if !case.has_fluid() {
        return Ok(None);
    }
    let params = FluidParams::from_case(case);
    let dim = case.dimension();
    let fresh = restored.is_none();
    let mut f = match restored {
        Some((particles, lists)) => {
            let n = &case.numerics;
            let re_max = n.re_laplacian.max(n.re_number_density);
            let layers = BoundaryLayers::for_radii(n.re_number_density, re_max);
            let ppe = PpeSolver::new(petsc, domain.comm(), &case.solver, dim)?;
            let mut f = Fluid::new(params, case, particles, layers, ppe);
            if let Some(l) = lists {
                f.resume_lists(l);
            }
            f
        }
        None => {
            let (mut particles, layers) = build_lattice(case, pose);
            domain.distribute(&mut particles);
            let ppe = PpeSolver::new(petsc, domain.comm(), &case.solver, dim)?;
            Fluid::new(params, case, particles, layers, ppe)
        }
    };
    configure_fluid(&mut f, petsc, stages, inject)?;
    if fresh && case.fluid.initial_pressure == InitialPressure::Hydrostatic {
        // The level in the world frame: the highest fluid particle centre plus l0/2.
        let top =
            f.p.pos
                .iter()
                .zip(&f.p.kind)
                .filter(|(_, k)| **k == Kind::Fluid)
                .map(|(p, _)| p.y)
                .fold(f64::NEG_INFINITY, f64::max);
        let level = domain.max_f64(top) + 0.5 * case.numerics.l0;
        f.set_hydrostatic_pressure(level);
    }
    Ok(Some(f))
}

impl<'a> Run<'a> {
    /// Output directory, case -> particles (or the checkpoint's) -> domain -> fluid -> motion -> series;
    /// then the status file and, on a fresh run, the first snapshot. Collective.
    pub(super) fn set_up(
        petsc: &'a Petsc<'a>,
        world: &mpi::topology::SimpleCommunicator,
        case: &'a Case,
        opts: &'a RunOptions,
    ) -> Result<Run<'a>, SimError> {
        use mpi::traits::Communicator;
        let l0 = case.numerics.l0;
        let mut domain = Domain::new(world.duplicate(), -8.0 * l0, case.tank.length + 8.0 * l0);
        let mut balancer = Balancer::new(&case.domain, &case.file, &mut domain)?;
        let stages = Stages::register(petsc).map_err(PpeError::from)?;
        prepare_output_dir(&domain, case, &opts.out_dir)?;
        let inject = Injection::from_env().map_err(SimError::Inject)?;
        let mut motion = Motion::from_case(case)?;
        let (clock, particles, saved_series) = match &opts.restart {
            Some(path) => {
                let r = checkpoint::read(&domain, path, case)?;
                if let Some(m) = opts.max_steps.filter(|&m| m <= r.state.step) {
                    return Err(SimError::MaxStepsReached {
                        max_steps: m,
                        step: r.state.step,
                        checkpoint: path.display().to_string(),
                    });
                }
                resume(&mut domain, &mut motion, &mut balancer, &r)?;
                (
                    Clock::restored(r.state),
                    Some((r.particles, r.lists)),
                    r.series,
                )
            }
            None => (Clock::start(case), None, None),
        };
        let center = crate::particles::roll_axis(case);
        let sample = motion.sample_at(clock.t);
        let pose = Pose::new(sample.phi, sample.phi_dot, center);
        let fluid = make_fluid(petsc, &mut domain, case, &pose, particles, (stages, inject))?;
        let probes = Probes::from_case(case, fluid.as_ref().map_or(0.0, |f| f.lap.re));
        let series = open_series(&domain, case, &probes, opts, saved_series)?;
        let first_step = clock.step;
        let mut run = Run {
            case,
            opts,
            domain,
            balancer,
            stages,
            inject,
            motion,
            center,
            sample,
            fluid,
            probes,
            series,
            clock,
            last_good: LastGood::default(),
            last_checkpoint: None,
            sums: StepReport::default(),
            sum_wall: 0.0,
            first_step,
            rejected_steps: 0,
            retries_this_step: 0,
            energy_since_row: [0.0; 8],
            n_fluid: 0,
        };
        let (step, t) = (run.clock.step, run.clock.t);
        on_root(&run.domain, || {
            Ok(io::write_status(
                &opts.out_dir,
                &status("running", step, t, "", None),
            )?)
        })?;
        let snap_dt = case.output.snapshot_interval;
        if let (Some(f), true) = (run.fluid.as_ref(), snap_dt > 0.0 && opts.restart.is_none()) {
            let c = &mut run.clock;
            write_snapshot(
                &run.domain,
                f,
                &opts.out_dir,
                &case.output,
                c.t,
                c.step,
                &mut c.xdmf,
            )?;
            c.next_snapshot += snap_dt;
        }
        Ok(run)
    }
}
