//! Checkpoint and restart on the coupled 2D TC9 case at l0 = 8 mm (roll ODE, PPE, slabs all involved):
//! at the same number of ranks a restarted run equals the uninterrupted one bit for bit; across 1 <-> 2
//! ranks the roll agrees within the PPE tolerance; SIGTERM/SIGUSR1 and a periodic checkpoint before a
//! SIGKILL leave a checkpoint that a restart continues from; a restarted run is configured like a fresh
//! one (its step phases are logged in their PETSc stages).
mod common;

use mps_petsc::io::{read_snapshot, read_status};
use mps_petsc::post::analysis::Series;
use mps_petsc::solver::stages::STAGE_NAMES;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Series columns that are wall-clock timings, so they differ between any two runs.
const TIMING: [&str; 6] = [
    "wall_time",
    "t_neighbors",
    "t_assembly",
    "t_amg_setup",
    "t_solve",
    "t_halo",
];

fn args(out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = [
        "run",
        "cases/antiroll_2d.toml",
        "--set",
        "numerics.l0=0.008",
        "--set",
        "output.snapshot_interval=0.01",
        "-q",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    a.push(out.display().to_string());
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

fn run_ok(np: usize, out: &Path, extra: &[&str]) {
    let a = args(out, extra);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = common::run(np, &a, 300);
    assert!(o.status.success(), "{a:?}\n{}", common::text(&o));
}

fn checkpoint(dir: &Path) -> String {
    dir.join("checkpoint.h5").display().to_string()
}

/// The series rows as text, without the timing columns: equal text means equal bits (shortest
/// round-trip formatting).
fn rows(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !TIMING.contains(&header[i]))
        .collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
}

fn assert_same_run(a: &Path, b: &Path, last_snapshot: &str) {
    let (ra, rb) = (rows(a), rows(b));
    assert_eq!(ra.len(), rb.len(), "row counts");
    for (k, (x, y)) in ra.iter().zip(&rb).enumerate() {
        assert_eq!(x, y, "series row {k} differs");
    }
    let sa = read_snapshot(&a.join(last_snapshot)).unwrap();
    let sb = read_snapshot(&b.join(last_snapshot)).unwrap();
    assert_eq!(sa, sb, "final snapshots differ");
}

#[test]
fn restart_at_the_same_np_is_bitwise_identical() {
    for np in [0usize, 2] {
        let a = common::scratch(&format!("restart_a_{np}"));
        let b = common::scratch(&format!("restart_b_{np}"));
        run_ok(np, &a, &["--max-steps", "200"]);
        run_ok(np, &b, &["--max-steps", "100"]);
        assert_eq!(read_status(&b).unwrap().state, "stopped");
        run_ok(
            np,
            &b,
            &["--max-steps", "200", "--restart", &checkpoint(&b)],
        );
        // t = 0.04 s: the fifth snapshot, written after the restart.
        assert_same_run(&a, &b, "snapshot_000004.h5");
        assert_eq!(rows(&a).len(), 200);
    }
}

fn phi(dir: &Path) -> Vec<f64> {
    Series::read_csv(&dir.join("series.csv"))
        .unwrap()
        .column("phi")
        .unwrap()
        .to_vec()
}

#[test]
fn restart_across_rank_counts_agrees_within_solver_tolerance() {
    // Reference on 1 rank, and halfway checkpoints on 1 and 2 ranks, each continued on the other count.
    let reference = common::scratch("restart_np_ref");
    run_ok(0, &reference, &["--max-steps", "300"]);
    for (np_first, np_second) in [(0usize, 2usize), (2, 0)] {
        let d = common::scratch(&format!("restart_np_{np_first}_{np_second}"));
        run_ok(np_first, &d, &["--max-steps", "150"]);
        run_ok(
            np_second,
            &d,
            &["--max-steps", "300", "--restart", &checkpoint(&d)],
        );
        let (p_ref, p) = (phi(&reference), phi(&d));
        assert_eq!(p_ref.len(), p.len());
        let scale = p_ref.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let err = p_ref
            .iter()
            .zip(&p)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        // The PPE is solved to rtol 1e-8; a different partition changes the rounding of each solve,
        // and the particle motion amplifies it. Measured (CG + Jacobi) 4.9e-7 (1 -> 2) and 6.9e-7
        // (2 -> 1) of max |phi| 150 steps after the restart; the bound is 1e-5.
        assert!(
            err <= 1e-5 * scale,
            "{np_first} -> {np_second} ranks: max |dphi| {err:.3e} against max |phi| {scale:.3e}"
        );
    }
}

/// Spawns a run, waits until its series has `rows` rows, sends `signal` to the process (mpirun for
/// np > 0) and waits for it to stop.
fn interrupt(
    np: usize,
    out: &Path,
    extra: &[&str],
    rows: usize,
    signal: &str,
) -> std::process::Output {
    let a = args(out, extra);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let child = common::command(np, &a).spawn().expect("spawn");
    let csv: PathBuf = out.join("series.csv");
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&csv).map_or(0, |t| t.lines().count());
        if n > rows {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run did not progress"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let ok = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(ok.success());
    common::wait_timeout(child, "interrupted run", 120)
}

#[test]
fn sigterm_checkpoints_and_the_restart_matches_the_uninterrupted_run() {
    let a = common::scratch("signal_a");
    run_ok(0, &a, &["--max-steps", "300"]);
    let b = common::scratch("signal_b");
    let o = interrupt(0, &b, &["--max-steps", "300"], 40, "-TERM");
    assert_eq!(o.status.code(), Some(3), "{}", common::text(&o));
    let st = read_status(&b).unwrap();
    assert_eq!(st.state, "interrupted", "{st:?}");
    assert!(st.step >= 40 && st.step < 300, "{st:?}");
    let csv = std::fs::read_to_string(b.join("series.csv")).unwrap();
    assert!(csv
        .lines()
        .last()
        .unwrap()
        .starts_with("# status: interrupted"));
    run_ok(0, &b, &["--max-steps", "300", "--restart", &checkpoint(&b)]);
    assert_same_run(&a, &b, "snapshot_000006.h5");
    assert_eq!(read_status(&b).unwrap().state, "stopped");
}

#[test]
fn signals_under_mpirun_stop_both_ranks_with_a_checkpoint() {
    // mpirun forwards SIGTERM (then kills after 1 s) and SIGUSR1 (without a kill) to the ranks.
    for signal in ["-TERM", "-USR1"] {
        let d = common::scratch(&format!("signal_mpi{signal}"));
        let o = interrupt(2, &d, &["--max-steps", "100000"], 20, signal);
        assert!(!o.status.success(), "{}", common::text(&o));
        let st = read_status(&d).unwrap_or_else(|e| panic!("{signal}: {e}\n{}", common::text(&o)));
        assert_eq!(st.state, "interrupted", "{signal}: {st:?}");
        let stop = st.step;
        let until = (stop + 5).to_string();
        run_ok(
            2,
            &d,
            &["--max-steps", &until, "--restart", &checkpoint(&d)],
        );
        assert_eq!(read_status(&d).unwrap().step, stop + 5);
    }
}

#[test]
fn periodic_checkpoint_survives_sigkill() {
    let a = common::scratch("kill_a");
    run_ok(0, &a, &["--max-steps", "200"]);
    let b = common::scratch("kill_b");
    let extra = [
        "--max-steps",
        "100000",
        "--set",
        "output.checkpoint_interval=0.01",
    ];
    let o = interrupt(0, &b, &extra, 130, "-KILL");
    assert!(!o.status.success());
    // Killed: the status still says running, nothing is marked complete, no temporary is left looking
    // like a result.
    assert_eq!(read_status(&b).unwrap().state, "running");
    let xdmf = std::fs::read_to_string(b.join("particles.xdmf")).unwrap();
    assert!(xdmf.contains("<Information Name=\"complete\" Value=\"0\"/>"));
    assert!(!b.join("series.h5").exists());
    let ck = hdf5::File::open(b.join("checkpoint.h5")).unwrap();
    let step = ck.attr("step").unwrap().read_scalar::<u64>().unwrap();
    assert!(
        step.is_multiple_of(50) && step >= 100,
        "checkpoint at step {step}"
    );
    drop(ck);
    run_ok(0, &b, &["--max-steps", "200", "--restart", &checkpoint(&b)]);
    assert_same_run(&a, &b, "snapshot_000004.h5");
}

#[test]
fn restart_refuses_a_checkpoint_of_another_case() {
    let d = common::scratch("restart_mismatch");
    run_ok(0, &d, &["--max-steps", "2"]);
    let mut a = args(&d, &["--restart", &checkpoint(&d)]);
    a.extend(["--set".into(), "fluid.density=1000.0".into()]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    for np in [0, 2] {
        let o = common::run(np, &a, 120);
        let t = common::text(&o);
        assert!(!o.status.success(), "{t}");
        assert!(
            t.contains("another case") && t.contains("fluid.density: 1000.0 / 998.0"),
            "{t}"
        );
        assert!(!t.contains("panicked"), "{t}");
    }
    // The snapshot fields stay: a run's snapshots and its index hold one set of datasets.
    let mut a = args(&d, &["--restart", &checkpoint(&d)]);
    a.extend([
        "--set".into(),
        "output.fields=[\"position\", \"kind\", \"id\"]".into(),
    ]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = common::run(0, &a, 120);
    let t = common::text(&o);
    assert!(!o.status.success() && t.contains("output.fields"), "{t}");
}

#[test]
fn restart_with_the_cfl_policy_is_bitwise_identical() {
    // The CFL controller (last speed, acceleration and dt) is part of the checkpoint.
    let cfl = [
        "--set",
        "numerics.dt_policy=cfl",
        "--set",
        "numerics.dt_max=1e-3",
    ];
    let a = common::scratch("restart_cfl_a");
    let b = common::scratch("restart_cfl_b");
    let with = |n: &str, extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = cfl.iter().map(|s| s.to_string()).collect();
        v.extend(["--max-steps".to_string(), n.to_string()]);
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    fn strs(v: &[String]) -> Vec<&str> {
        v.iter().map(String::as_str).collect()
    }
    run_ok(0, &a, &strs(&with("120", &[])));
    run_ok(0, &b, &strs(&with("60", &[])));
    let ck = checkpoint(&b);
    run_ok(0, &b, &strs(&with("120", &["--restart", &ck])));
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra, rb);
    // The controller grew dt from 2e-4: the policy was active.
    let dt = Series::read_csv(&a.join("series.csv"))
        .unwrap()
        .column("dt")
        .unwrap()
        .to_vec();
    assert!(dt[119] > 2.5e-4, "dt {}", dt[119]);
}

/// The stage names of a `-log_view` report's "Summary of Stages" table (PETSc lists a stage there once
/// something ran in it).
fn logged_stages(log: &str) -> Vec<String> {
    log.lines()
        .skip_while(|l| !l.starts_with("Summary of Stages"))
        .skip(2)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split(':').nth(1).map(|s| s.trim().to_string()))
        .collect()
}

#[test]
fn a_restarted_run_logs_its_step_phases_in_their_stages() {
    // A restart builds its fluid from the checkpoint instead of the lattice; it must be configured like
    // a fresh run (the same function sets the log stages and the -mps_* options), so that -log_view
    // breaks a restarted run down by phase too. The fresh run is the control.
    let d = common::scratch("restart_log_view");
    for extra in [
        vec!["--max-steps", "5", "-log_view"],
        vec![
            "--max-steps",
            "10",
            "--restart",
            &checkpoint(&d),
            "-log_view",
        ],
    ] {
        let a = args(&d, &extra);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = common::run(0, &a, 120);
        let t = common::text(&o);
        assert!(o.status.success(), "{a:?}\n{t}");
        let stages = logged_stages(&t);
        for name in STAGE_NAMES {
            assert!(
                stages.iter().any(|s| s == name),
                "{a:?}: stage {name} missing from -log_view's summary {stages:?}\n{t}"
            );
        }
    }
}

/// `--max-steps` counts from t = 0, so a restart with a count at or below the checkpoint's step has
/// nothing to run: a clear error naming the checkpoint and its step, once on 2 ranks, and a non-zero
/// exit, not a "done" over no steps.
#[test]
fn restart_below_max_steps_is_an_error() {
    let d = common::scratch("restart_max_steps");
    run_ok(0, &d, &["--max-steps", "60"]);
    let ck = checkpoint(&d);
    let a = args(&d, &["--max-steps", "30", "--restart", &ck]);
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let o = common::run(2, &a, 300);
    let t = common::text(&o);
    assert!(!o.status.success(), "{t}");
    let want = format!("the checkpoint {ck} is already at step 60");
    assert_eq!(t.matches(&want).count(), 1, "{t}");
    assert!(!t.contains("done:"), "{t}");
}
