//! Command line: clap for mps-petsc's own arguments; PETSc options (`-ksp_type cg`, `-log_view`) are
//! split off first and handed to PetscInitialize.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(
    name = "mps-petsc",
    version,
    about = "MPI-parallel, PETSc-backed MPS solver for sloshing in rolling tanks",
    after_help = "PETSc options (single dash, e.g. -ksp_type cg -pc_type gamg -ksp_monitor -log_view) may be \
                  given anywhere and are passed to PETSc; they override the case's [solver] section.\n\
                  `mps-petsc CASE.toml` is short for `mps-petsc run CASE.toml`."
)]
pub struct Cli {
    /// Print no progress lines.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a case.
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Output directory (default: the case's output.directory).
        #[arg(short, long)]
        out: Option<PathBuf>,
        /// Override a case key, e.g. --set numerics.l0=0.008 (repeatable).
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
        /// Stop after this many steps in all, counted from t = 0 (benchmarks; a checkpoint is written).
        #[arg(long)]
        max_steps: Option<u64>,
        /// Resume from a checkpoint (OUTDIR/checkpoint.h5) written by the same case.
        #[arg(long, value_name = "FILE")]
        restart: Option<PathBuf>,
    },
    /// The case's tank and water by linear potential-flow sloshing theory (2D modal model,
    /// src/tank/linear_sloshing.rs) instead of particles: the coupled roll equation, or the prescribed roll.
    /// Writes OUT/series.csv with the roll columns in about a second; `analyze` reads it like a run.
    Linear {
        case: PathBuf,
        /// Output directory (default: the case's output.directory with "_linear").
        #[arg(short, long)]
        out: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
        /// Number of antisymmetric modes.
        #[arg(long, default_value_t = 40)]
        modes: usize,
        /// Modal damping ratio (the side walls' and bottom's laminar layers give about 0.008 in TC9).
        #[arg(long, default_value_t = 0.008)]
        zeta: f64,
        /// Time step, s.
        #[arg(long, default_value_t = 1e-3)]
        dt: f64,
    },
    /// Validate a case and print its summary.
    Check {
        case: PathBuf,
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
    },
    /// Analyse a run's series: peaks, phases, errors against a record; writes the roll plot.
    Analyze {
        /// A run's output directory (holding series.csv).
        outdir: PathBuf,
        /// Measured record (CSV with t_s and a roll column in degrees).
        #[arg(long)]
        experiment: Option<PathBuf>,
        /// Roll column of the experiment file.
        #[arg(long, default_value = "roll_water_deg")]
        experiment_column: String,
        /// Another run (e.g. the empty tank) to plot alongside.
        #[arg(long)]
        compare: Option<PathBuf>,
        /// Analyse the last this many periods for amplitudes and phases.
        #[arg(long, default_value_t = 5)]
        periods: usize,
        /// The run's case: with --experiment, its roll equation turns the measured roll into the fluid
        /// moment the experiment implies, compared window by window with the run's q_fluid.
        #[arg(long, value_name = "CASE")]
        case: Option<PathBuf>,
    },
    /// Fit the structure model (I0, S_G, K, B) to an empty-tank roll record: equation-error least
    /// squares, then an output-error (Levenberg-Marquardt) fit of the simulated roll; prints both against
    /// the case's parameters and writes OUT/identified_roll.csv and .png.
    Identify {
        /// A coupled case whose [roll] table and slider record drive the fit (e.g. cases/empty_tank.toml).
        case: PathBuf,
        #[arg(long = "set", value_name = "KEY.PATH=VALUE")]
        set: Vec<String>,
        /// Measured record (CSV with t_s and a roll column in degrees).
        #[arg(long)]
        experiment: PathBuf,
        /// Roll column of the experiment file: the empty tank's.
        #[arg(long, default_value = "roll_empty_deg")]
        experiment_column: String,
        /// Output directory.
        #[arg(short, long, default_value = "out/identify")]
        out: PathBuf,
    },
    /// Solve PPE systems dumped by a run (-mps_dump_ppe DIR) with the solver the PETSc options give;
    /// prints iterations, setup and solve times (run_scripts/compare_preconditioners).
    PpeBench {
        /// Files written by -mps_dump_ppe (matrix, right-hand side, initial guess).
        files: Vec<PathBuf>,
        /// Dimension of the case the systems came from (selects the tuned AMG threshold).
        #[arg(long, default_value_t = 2)]
        dim: usize,
        /// Start from zero instead of the previous step's pressure.
        #[arg(long)]
        zero_guess: bool,
        /// hypre at BoomerAMG's own defaults, not mps-petsc's tuned ones.
        #[arg(long)]
        untuned: bool,
        #[arg(long, default_value_t = 1e-8)]
        rtol: f64,
        /// Solve each system this many times and keep the fastest.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Robustness figures of a run (outcome, particle conservation, particles through a wall, energy
    /// balance) as a markdown table row; --header prints the header first.
    Audit {
        /// A run's output directory.
        outdir: PathBuf,
        /// Name of the row (default: the directory name).
        #[arg(long)]
        name: Option<String>,
        #[arg(long)]
        header: bool,
    },
    /// Plot columns of any CSV table (header row; numeric x and y columns) to FILE_STEM.png and .svg,
    /// optionally one curve per distinct value of a label column (text or numbers).
    Plot {
        /// The table (CSV with a header row).
        table: PathBuf,
        /// Column on the x axis.
        #[arg(long)]
        x: String,
        /// Column(s) on the y axis (repeatable).
        #[arg(long, required = true)]
        y: Vec<String>,
        /// One curve per distinct value of this column.
        #[arg(long)]
        label: Option<String>,
        /// Logarithmic x axis (non-positive x left out).
        #[arg(long)]
        logx: bool,
        /// Logarithmic y axis (non-positive y left out).
        #[arg(long)]
        logy: bool,
        #[arg(long, value_enum, default_value_t = crate::post::plot::PlotStyle::Lines)]
        style: crate::post::plot::PlotStyle,
        /// Output path without extension (default: TABLE without .csv, '_', the y columns).
        #[arg(long, value_name = "FILE_STEM")]
        out: Option<PathBuf>,
        #[arg(long)]
        title: Option<String>,
        /// x axis label (default: the column name).
        #[arg(long)]
        xlabel: Option<String>,
        /// y axis label (default: the column names).
        #[arg(long)]
        ylabel: Option<String>,
    },
    /// Print the table of every case key with its unit and default (docs/keys.md).
    Keys,
    /// Installation check: solves 2D and 3D Poisson problems with a known solution through PETSc.
    Selftest {
        /// Grid points per direction.
        #[arg(long, default_value_t = 64)]
        n: usize,
    },
}

/// Splits argv into mps-petsc's arguments and PETSc's. A PETSc option is a single-dash word of two or more
/// characters (`-ksp_type`); its value is the next word unless that starts with '-' or names a case file.
/// A bare `mps-petsc CASE.toml` becomes `mps-petsc run CASE.toml`.
pub fn split_args(args: &[String]) -> (Vec<String>, Vec<String>) {
    let mut ours = Vec::new();
    let mut petsc = Vec::new();
    let mut it = args.iter().peekable();
    if let Some(prog) = it.next() {
        ours.push(prog.clone());
    }
    while let Some(a) = it.next() {
        let is_petsc = a.len() > 2
            && a.starts_with('-')
            && !a.starts_with("--")
            && a[1..]
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic());
        if is_petsc {
            petsc.push(a.clone());
            if let Some(next) = it.peek() {
                if !next.starts_with('-') && !next.ends_with(".toml") {
                    petsc.push((*next).clone());
                    it.next();
                }
            }
        } else {
            ours.push(a.clone());
        }
    }
    const SUBCOMMANDS: [&str; 12] = [
        "run",
        "linear",
        "identify",
        "check",
        "analyze",
        "plot",
        "keys",
        "audit",
        "selftest",
        "ppe-bench",
        "help",
        "--help",
    ];
    let first_positional = ours.iter().skip(1).position(|a| !a.starts_with('-'));
    if let Some(k) = first_positional {
        let a = &ours[k + 1];
        if !SUBCOMMANDS.contains(&a.as_str()) && a.ends_with(".toml") {
            ours.insert(k + 1, "run".into());
        }
    }
    (ours, petsc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn petsc_options_are_split_off_and_bare_case_means_run() {
        let (ours, petsc) = split_args(&s(&[
            "mps-petsc",
            "cases/a.toml",
            "-ksp_type",
            "cg",
            "-log_view",
            "--out",
            "x",
            "-q",
        ]));
        assert_eq!(
            ours,
            s(&["mps-petsc", "run", "cases/a.toml", "--out", "x", "-q"])
        );
        assert_eq!(petsc, s(&["-ksp_type", "cg", "-log_view"]));
        let (ours, _) = split_args(&s(&["mps-petsc", "check", "a.toml"]));
        assert_eq!(ours, s(&["mps-petsc", "check", "a.toml"]));
    }
}
