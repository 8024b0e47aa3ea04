//! The mps-petsc binary: parses the command line, runs the commands that need no MPI (analyze, plot,
//! audit, linear, keys) directly, and the others under MPI and PETSc; an error is reported once, by
//! rank 0 (src/app/errors.rs).

use anyhow::Context;
use clap::Parser;
use mpi::traits::*;
use mps_petsc::app::cli::{split_args, Cli, Command};
use mps_petsc::app::errors::{self, error_text, print_before_mpi};
use mps_petsc::base::geometry::Pose;
use mps_petsc::config::case::{Case, MotionMode};
use mps_petsc::particles::build_lattice;
use mps_petsc::solver::petsc::Petsc;
use mps_petsc::tank::motion::Motion;
use mps_petsc::{app::selftest, app::sim, post::report};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Exit code of a run stopped by SIGINT, SIGTERM or SIGUSR1 after writing its checkpoint.
const EXIT_INTERRUPTED: u8 = 3;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let (ours, petsc_args) = split_args(&args);
    // Usage errors and --help/--version are handled before MPI starts.
    let cli = match Cli::try_parse_from(&ours) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            // Under a launcher every rank parses the same words: rank 0 answers.
            if errors::launcher_rank().unwrap_or(0) == 0 {
                let _ = e.print();
            }
            return ExitCode::from(code);
        }
    };
    if let Command::Analyze {
        outdir,
        experiment,
        experiment_column,
        compare,
        periods,
        case,
    } = &cli.command
    {
        let req = report::AnalyzeRequest {
            outdir: outdir.clone(),
            experiment: experiment.clone(),
            experiment_column: experiment_column.clone(),
            compare: compare.clone(),
            periods: *periods,
            case: case.clone(),
        };
        return match report::analyze(&req) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                print_before_mpi(&format!("error: {}", error_text(&e)));
                ExitCode::FAILURE
            }
        };
    }
    if let Command::Identify {
        case,
        set,
        experiment,
        experiment_column,
        out,
    } = &cli.command
    {
        let req = mps_petsc::post::identification::IdentifyRequest {
            case: case.clone(),
            set: set.clone(),
            experiment: experiment.clone(),
            experiment_column: experiment_column.clone(),
            out: out.clone(),
        };
        return match mps_petsc::post::identification::identify(&req) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                print_before_mpi(&format!("error: {}", error_text(&e)));
                ExitCode::FAILURE
            }
        };
    }
    if let Command::Audit {
        outdir,
        name,
        header,
    } = &cli.command
    {
        let (state, message) = match mps_petsc::io::read_status(outdir) {
            Ok(st) => (st.state, st.message),
            Err(e) => ("unknown".to_string(), e.to_string()),
        };
        return match mps_petsc::post::audit::audit(outdir, &state, &message) {
            Ok(a) => {
                use std::io::Write;
                let name = name.clone().unwrap_or_else(|| {
                    outdir
                        .file_name()
                        .map_or(String::new(), |n| n.to_string_lossy().into_owned())
                });
                let mut text = String::new();
                if *header {
                    text.push_str(&mps_petsc::post::audit::header());
                    text.push('\n');
                }
                text.push_str(&a.row(&name));
                text.push('\n');
                // A closed pipe (audit | head) is not an error worth a panic.
                let _ = std::io::stdout().write_all(text.as_bytes());
                ExitCode::SUCCESS
            }
            Err(e) => {
                print_before_mpi(&format!("error: {e}"));
                ExitCode::FAILURE
            }
        };
    }
    if let Command::Plot {
        table,
        x,
        y,
        label,
        logx,
        logy,
        style,
        out,
        title,
        xlabel,
        ylabel,
    } = &cli.command
    {
        let req = mps_petsc::post::plot::PlotRequest {
            table: table.clone(),
            x: x.clone(),
            ys: y.clone(),
            label: label.clone(),
            logx: *logx,
            logy: *logy,
            style: *style,
            out: out.clone(),
            title: title.clone(),
            xlabel: xlabel.clone(),
            ylabel: ylabel.clone(),
        };
        return match mps_petsc::post::plot::plot_table(&req) {
            Ok([png, svg]) => {
                println!("plot: {}, {}", png.display(), svg.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                print_before_mpi(&format!("error: {e}"));
                ExitCode::FAILURE
            }
        };
    }
    if let Command::Linear {
        case,
        out,
        set,
        modes,
        zeta,
        dt,
    } = &cli.command
    {
        return match linear(case, out.as_deref(), set, *modes, *zeta, *dt) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                print_before_mpi(&format!("error: {}", error_text(&e)));
                ExitCode::FAILURE
            }
        };
    }
    if let Command::Keys = cli.command {
        print!("{}", mps_petsc::config::keys::markdown_table());
        return ExitCode::SUCCESS;
    }
    let Some(universe) = mpi::initialize() else {
        print_before_mpi("error: MPI could not be initialized");
        return ExitCode::FAILURE;
    };
    let world = universe.world();
    // A first SIGINT/SIGTERM/SIGUSR1 asks the run to checkpoint and stop at the end of the step (every
    // rank agrees on it each step); a second one exits at once. Registered after MPI and PETSc, so
    // their own handlers do not replace ours.
    let stop = Arc::new(AtomicBool::new(false));
    let result = match Petsc::initialize(&universe, &petsc_args) {
        Ok(petsc) => {
            let r =
                install_signal_handlers(&stop).and_then(|()| dispatch(&petsc, &world, &cli, &stop));
            drop(petsc);
            r
        }
        Err(e) => Err(anyhow::Error::new(e).context("PETSc initialization failed")),
    };
    // Every rank reaches here; rank 0 prints each distinct error once, and every rank exits with
    // failure if any failed.
    if let Some(text) = errors::report(&world, result.as_ref().err()) {
        errors::print_lines(&text);
    }
    let any_failed = errors::any_failed(&world, result.is_err());
    match result {
        _ if any_failed => ExitCode::FAILURE,
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::Interrupted) => ExitCode::from(EXIT_INTERRUPTED),
        Err(_) => ExitCode::FAILURE,
    }
}

enum Outcome {
    Done,
    Interrupted,
}

fn install_signal_handlers(stop: &Arc<AtomicBool>) -> anyhow::Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
    for sig in [SIGINT, SIGTERM, SIGUSR1] {
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(stop))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(stop)))
            .with_context(|| format!("cannot install the handler of signal {sig}"))?;
    }
    Ok(())
}

fn dispatch(
    petsc: &Petsc,
    world: &mpi::topology::SimpleCommunicator,
    cli: &Cli,
    stop: &Arc<AtomicBool>,
) -> anyhow::Result<Outcome> {
    let root = world.rank() == 0;
    match &cli.command {
        Command::Run {
            case,
            out,
            set,
            max_steps,
            restart,
        } => {
            let c = errors::agree(world, Case::load(case, set).map_err(Into::into))?;
            let out_dir = out.clone().unwrap_or_else(|| c.output.directory.clone());
            if root && !cli.quiet {
                eprintln!(
                    "mps-petsc {}: {} on {} rank(s), {}",
                    env!("CARGO_PKG_VERSION"),
                    case.display(),
                    world.size(),
                    petsc.version()
                );
            }
            let opts = sim::RunOptions {
                out_dir,
                quiet: cli.quiet,
                max_steps: *max_steps,
                restart: restart.clone(),
                stop: Some(Arc::clone(stop)),
            };
            let s = sim::run(petsc, world, &c, &opts)?;
            if root && s.interrupted {
                eprintln!(
                    "interrupted at step {}, t = {:.6} s: checkpoint {}; go on with --restart {}",
                    s.steps,
                    s.end_time,
                    s.checkpoint
                        .as_ref()
                        .map_or(String::new(), |p| p.display().to_string()),
                    s.checkpoint
                        .as_ref()
                        .map_or(String::new(), |p| p.display().to_string()),
                );
            }
            if s.interrupted {
                return Ok(Outcome::Interrupted);
            }
            if root {
                println!(
                    "done: {} steps to t = {:.4} s in {:.1} s wall; {} fluid particles; {} snapshots; output in {}",
                    s.steps,
                    s.end_time,
                    s.wall_s,
                    s.n_fluid,
                    s.snapshots,
                    s.out_dir.display()
                );
                println!(
                    "per step: {:.3} ms total; neighbours {:.3} ms, PPE assembly {:.3} ms, AMG setup {:.3} ms, solve {:.3} ms ({:.1} its), halo {:.3} ms; matrix pattern reused in {:.0}% of steps; neighbour lists built {} times",
                    1e3 * s.mean_step_s,
                    1e3 * s.mean_neighbors_s,
                    1e3 * s.mean_assembly_s,
                    1e3 * s.mean_setup_s,
                    1e3 * s.mean_solve_s,
                    s.mean_iterations,
                    1e3 * s.mean_halo_s,
                    100.0 * s.pattern_reused as f64 / s.steps_taken.max(1) as f64,
                    s.list_builds
                );
                if s.rejected_steps > 0 {
                    println!(
                        "{} step tries rejected (a particle moved more than half a spacing) and taken again with half the dt: series column rejected_steps",
                        s.rejected_steps
                    );
                }
            }
            if root && c.output.surge_front && s.n_fluid > 0 {
                let [x0, x1] = c.fluid_region_x();
                mps_petsc::post::surge::report(&s.out_dir, x1 - x0, c.fluid.gravity)?;
            }
            Ok(Outcome::Done)
        }
        Command::Check { case, set } => {
            let c = errors::agree(world, Case::load(case, set).map_err(Into::into))?;
            if root {
                print_summary(&c)?;
            }
            Ok(Outcome::Done)
        }
        Command::Selftest { n } => {
            for (dim, n) in [(2, *n), (3, (*n / 3).max(8))] {
                let r = selftest::poisson(petsc, world, dim, n, 1e-10)
                    .with_context(|| format!("{dim}D Poisson self-test"))?;
                if root {
                    println!(
                        "poisson {}D n={} unknowns={} ranks={} iterations={} reason={} max_error={:.3e} bound={:.3e} {}",
                        r.dim,
                        r.n,
                        r.unknowns,
                        world.size(),
                        r.iterations,
                        r.reason,
                        r.max_error,
                        r.bound,
                        if r.max_error < r.bound && r.reason > 0 { "PASS" } else { "FAIL" }
                    );
                }
                if !(r.max_error < r.bound && r.reason > 0) {
                    anyhow::bail!(
                        "{dim}D Poisson self-test failed: error {:.3e} against bound {:.3e}, reason {}",
                        r.max_error,
                        r.bound,
                        r.reason
                    );
                }
            }
            Ok(Outcome::Done)
        }
        Command::PpeBench {
            files,
            dim,
            zero_guess,
            untuned,
            rtol,
            repeat,
        } => {
            if files.is_empty() {
                anyhow::bail!(
                    "ppe-bench: no system files given (write them with -mps_dump_ppe DIR)"
                );
            }
            let opts = mps_petsc::solver::ppe_bench::BenchOptions {
                files: files.clone(),
                dim: *dim,
                zero_guess: *zero_guess,
                untuned: *untuned,
                rtol: *rtol,
                repeat: *repeat,
            };
            let r = mps_petsc::solver::ppe_bench::run(petsc, world, &opts)?;
            if root {
                println!(
                    "systems={} unknowns={:.0} iterations={:.2} setup_ms={:.3} solve_ms={:.3} total_ms={:.3}",
                    r.systems,
                    r.unknowns,
                    r.iterations,
                    1e3 * r.setup_s,
                    1e3 * r.solve_s,
                    1e3 * (r.setup_s + r.solve_s)
                );
            }
            Ok(Outcome::Done)
        }
        Command::Analyze { .. }
        | Command::Plot { .. }
        | Command::Keys
        | Command::Audit { .. }
        | Command::Identify { .. }
        | Command::Linear { .. } => {
            unreachable!("handled before MPI")
        }
    }
}

fn linear(
    case: &std::path::Path,
    out: Option<&std::path::Path>,
    set: &[String],
    modes: usize,
    zeta: f64,
    dt: f64,
) -> anyhow::Result<()> {
    if modes == 0 {
        anyhow::bail!("linear: --modes must be at least 1 (got {modes})");
    }
    if !(0.0..1.0).contains(&zeta) {
        anyhow::bail!("linear: --zeta is a damping ratio in [0, 1) (got {zeta})");
    }
    if !(dt > 0.0 && dt.is_finite()) {
        anyhow::bail!("linear: --dt must be a positive time step in s (got {dt})");
    }
    let c = Case::load(case, set)?;
    let out = out.map_or_else(
        || std::path::PathBuf::from(format!("{}_linear", c.output.directory.display())),
        |p| p.to_path_buf(),
    );
    let t0 = std::time::Instant::now();
    let r = mps_petsc::tank::linear_sloshing::run_case(&c, &out, modes, zeta, dt)?;
    println!(
        "linear sloshing: {} steps to t = {:.3} s in {:.2} s wall; first mode {:.4} rad/s; peak |roll| {:.3} deg; {}",
        r.steps,
        c.numerics.end_time,
        t0.elapsed().as_secs_f64(),
        r.first_mode_rad_s,
        r.peak_roll_deg,
        out.join("series.csv").display()
    );
    Ok(())
}

fn print_summary(c: &Case) -> anyhow::Result<()> {
    let n = &c.numerics;
    println!(
        "case: {}{}",
        c.file,
        if c.title.is_empty() {
            String::new()
        } else {
            format!(" ({})", c.title)
        }
    );
    println!(
        "  tank: {} m long x {} m high x {} m broad, roll axis {} m above the bottom at mid-length{}",
        c.tank.length,
        c.tank.height,
        c.tank.breadth,
        c.tank.axis_height,
        if c.tank.lid { ", closed" } else { ", open top" }
    );
    println!("  dimension: {}D", n.dimension);
    let motion = Motion::from_case(c)?;
    let phi0 = motion.sample_at(0.0).phi;
    if c.has_fluid() {
        let pose = Pose::new(phi0, 0.0, mps_petsc::particles::roll_axis(c));
        let (p, layers) = build_lattice(c, &pose);
        let k = p.counts_owned();
        println!(
            "  particles: {} fluid, {} wall ({} layers), {} dummy ({} layers), {} total",
            k.fluid,
            k.wall,
            layers.wall,
            k.dummy,
            layers.dummy,
            p.len()
        );
        use mps_petsc::config::footprint::{available_memory, estimate, human_bytes};
        let f = estimate(c);
        let (available, source) = available_memory();
        println!(
            "  memory: about {} estimated ({:.0} particles with neighbour lists and PPE rows); {} available ({source})",
            human_bytes(f.bytes),
            f.active,
            human_bytes(available)
        );
        let [x0, x1] = c.fluid_region_x();
        println!(
            "  fluid: density {} kg/m3, nu {} m2/s, fill {} m over x in [{}, {}] m, g = {} m/s2",
            c.fluid.density,
            c.fluid.kinematic_viscosity,
            c.fluid.fill_height,
            x0,
            x1,
            c.fluid.gravity
        );
        if c.fluid.turbulence == mps_petsc::config::case::Turbulence::Sps {
            println!(
                "  turbulence: SPS eddy viscosity, Cs = {}",
                c.fluid
                    .sps_cs
                    .unwrap_or(mps_petsc::config::case::SPS_CS_GOTOH)
            );
        }
    } else {
        println!("  particles: none (empty tank: the roll equation alone, no PPE)");
    }
    println!(
        "  l0 = {} m; radii {} l0 (number density, gradient) and {} l0 (Laplacian); {}; surface alpha {} |F0|, beta {} n0",
        n.l0,
        n.re_number_density,
        n.re_laplacian,
        match n.density_speed {
            Some(c) => format!("density term of speed {c} m/s"),
            None => format!("gamma {}", n.gamma),
        },
        n.surface_alpha,
        n.surface_beta
    );
    match n.dt_policy {
        mps_petsc::config::case::DtPolicy::Fixed => println!("  dt: fixed {} s", n.dt),
        mps_petsc::config::case::DtPolicy::Cfl => println!(
            "  dt: CFL {} within [{}, {}] s",
            n.cfl,
            n.dt_min,
            c.dt_max()
        ),
    }
    match n.dt_policy {
        mps_petsc::config::case::DtPolicy::Fixed => println!(
            "  end time: {} s ({} steps)",
            n.end_time,
            (n.end_time / n.dt).ceil()
        ),
        mps_petsc::config::case::DtPolicy::Cfl => println!(
            "  end time: {} s (at least {} steps at dt_max)",
            n.end_time,
            (n.end_time / c.dt_max()).ceil()
        ),
    }
    println!(
        "  neighbour lists: re + skin, skin {} l0{}",
        n.skin(),
        if n.skin.is_some() {
            ""
        } else {
            " (the default for this time step)"
        }
    );
    let mode = match c.motion.mode {
        MotionMode::Fixed => format!("fixed at {} deg heel", c.motion.heel_deg),
        MotionMode::Prescribed => "prescribed roll".to_string(),
        MotionMode::Coupled => {
            let r = c
                .roll
                .as_ref()
                .map(|r| format!("{:?}", r.slider))
                .unwrap_or_default();
            format!("coupled roll equation, slider {r}")
        }
    };
    println!("  motion: {mode}");
    println!(
        "  output: {} ; series every {} step(s){}; snapshots {}",
        c.output.directory.display(),
        c.output.series_every,
        if c.output.surge_front {
            " with front_x"
        } else {
            ""
        },
        if c.output.snapshot_interval > 0.0 {
            format!(
                "every {} s, fields {}",
                c.output.snapshot_interval,
                c.output.fields.join(", ")
            )
        } else {
            "off".into()
        }
    );
    if c.output.checkpoint_interval > 0.0 {
        println!(
            "  checkpoints: every {} s (and when a run stops early)",
            c.output.checkpoint_interval
        );
    } else {
        println!("  checkpoints: when a run stops early (--max-steps, a signal, a failure)");
    }
    for p in &c.probes {
        println!(
            "  probe {}: {:?} in the {:?} frame at {:?} m -> column {}",
            p.name,
            p.kind,
            p.frame,
            p.position,
            p.column()
        );
    }
    println!(
        "  solver: {} + {}, rtol {}, max {} iterations, initial guess {:?}",
        c.solver.ksp_type,
        c.solver.pc_type,
        c.solver.rtol,
        c.solver.max_iterations,
        c.solver.initial_guess
    );
    Ok(())
}
