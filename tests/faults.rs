//! Runtime failures, planted with the test-only hook MPS_INJECT_FAULT (src/mps/fault.rs) on one rank of two:
//! each must be detected in the step it happens, agreed by both ranks (no hang: every run has a timeout),
//! reported with what, where, which particle, step and time, exit non-zero, and leave the last good
//! snapshot, a checkpoint of the last good state and a series marked incomplete.
mod common;

use mps_petsc::io::{read_snapshot, read_status};
use std::path::Path;

const STEP: u64 = 30;

fn base_args(out: &Path) -> Vec<String> {
    [
        "run",
        "cases/antiroll_2d.toml",
        "--set",
        "numerics.l0=0.008",
        "--set",
        "output.snapshot_interval=0.002",
        "--max-steps",
        "60",
        "-q",
        "--out",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([out.display().to_string()])
    .collect()
}

fn run_with_fault(np: usize, spec: &str, extra: &[&str], out: &Path) -> String {
    let mut args = base_args(out);
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut cmd = common::command(np, &a);
    cmd.env("MPS_INJECT_FAULT", spec);
    let o = common::run_command(cmd, spec, 120);
    let t = common::text(&o);
    assert!(!o.status.success(), "{spec}: exit 0\n{t}");
    assert!(!t.contains("panicked"), "{spec}: panic\n{t}");
    t
}

/// The files a failed run must leave, and their completion marks.
fn check_kept(out: &Path, spec: &str) {
    let st = read_status(out).unwrap_or_else(|e| panic!("{spec}: {e}"));
    assert_eq!(st.state, "failed", "{spec}: {st:?}");
    assert_eq!(st.step, STEP, "{spec}: {st:?}");
    // The checkpoint holds the state before the failed step.
    let ck = hdf5::File::open(out.join("checkpoint.h5")).expect("checkpoint");
    let attr = |n: &str| ck.attr(n).unwrap().read_scalar::<u64>().unwrap();
    assert_eq!(attr("complete"), 1, "{spec}");
    assert_eq!(attr("step"), STEP, "{spec}");
    // The last good snapshot: t = 0.006 s after step 30 is the fourth (0, 0.002, 0.004, 0.006).
    let snap = read_snapshot(&out.join("snapshot_000003.h5"))
        .unwrap_or_else(|e| panic!("{spec}: last good snapshot: {e}"));
    assert_eq!(snap.step, STEP, "{spec}");
    assert!(!out.join("snapshot_000004.h5").exists(), "{spec}");
    // The series: rows up to the last good step, marked incomplete.
    let csv = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let last = csv.lines().last().unwrap();
    assert!(last.starts_with("# status: failed"), "{spec}: {last}");
    assert_eq!(csv.lines().count(), 1 + STEP as usize + 1, "{spec}");
    let h5 = hdf5::File::open(out.join("series.h5")).expect("series.h5");
    let complete = h5
        .group("series")
        .unwrap()
        .attr("complete")
        .unwrap()
        .read_scalar::<u8>()
        .unwrap();
    assert_eq!(complete, 0, "{spec}");
    let xdmf = std::fs::read_to_string(out.join("particles.xdmf")).unwrap();
    assert!(
        xdmf.contains("<Information Name=\"complete\" Value=\"0\"/>"),
        "{spec}"
    );
}

/// Diagnostic words for a fault at STEP (t = 0.006 s): what, where, which particle, when.
fn check_message(t: &str, spec: &str, what: &[&str], rank: Option<usize>) {
    for w in what {
        assert!(t.contains(w), "{spec}: message lacks {w:?}\n{t}");
    }
    for w in [
        "particle id",
        "m",
        &format!("step {STEP}"),
        "t = 0.006000 s",
        "kept: checkpoint",
    ] {
        assert!(t.contains(w), "{spec}: message lacks {w:?}\n{t}");
    }
    assert!(
        t.contains(" at (") || t.contains("position ("),
        "{spec}: no position\n{t}"
    );
    if let Some(r) = rank {
        assert!(
            t.contains(&format!("detected on rank {r}")),
            "{spec}: rank\n{t}"
        );
    }
}

#[test]
fn nan_on_rank_1_stops_both_ranks_and_restarts() {
    let out = common::scratch("fault_nan");
    let spec = format!("nan@step={STEP},rank=1");
    let t = run_with_fault(2, &spec, &[], &out);
    check_message(&t, &spec, &["NaN or infinite value in velocity"], Some(1));
    check_kept(&out, &spec);
    // The checkpoint of the last good state goes on without the fault.
    let ck = out.join("checkpoint.h5").display().to_string();
    let mut args = base_args(&out);
    args.extend(["--restart".to_string(), ck]);
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = common::run(2, &a, 120);
    assert!(o.status.success(), "{}", common::text(&o));
    assert_eq!(read_status(&out).unwrap().step, 60);
}

#[test]
fn nan_on_rank_0_stops_both_ranks() {
    let out = common::scratch("fault_nan_rank0");
    let spec = format!("nan@step={STEP},rank=0");
    let t = run_with_fault(2, &spec, &[], &out);
    check_message(&t, &spec, &["NaN or infinite value in velocity"], Some(0));
    check_kept(&out, &spec);
}

#[test]
fn escape_is_detected_on_one_and_two_ranks() {
    for np in [0usize, 2] {
        let out = common::scratch(&format!("fault_escape_{np}"));
        let spec = format!("escape@step={STEP},rank={}", np.saturating_sub(1));
        let t = run_with_fault(np, &spec, &[], &out);
        check_message(&t, &spec, &["escaped the tank"], None);
        check_kept(&out, &spec);
    }
}

#[test]
fn density_collapse_on_rank_1() {
    let out = common::scratch("fault_collapse");
    let spec = format!("collapse@step={STEP},rank=1");
    let t = run_with_fault(2, &spec, &[], &out);
    check_message(
        &t,
        &spec,
        &[
            "number-density collapse",
            "fluid particles sit in holes",
            "n0",
            "on rank 1",
        ],
        None,
    );
    check_kept(&out, &spec);
}

#[test]
fn ppe_divergence_on_rank_1() {
    let out = common::scratch("fault_ppe");
    let spec = format!("ppe@step={STEP},rank=1");
    let t = run_with_fault(2, &spec, &[], &out);
    check_message(&t, &spec, &["PPE divergence", "DIVERGED_NANORINF"], None);
    check_kept(&out, &spec);
}

#[test]
fn dt_collapse_on_rank_1() {
    let out = common::scratch("fault_dt");
    let spec = format!("dt@step={STEP},rank=1");
    let t = run_with_fault(2, &spec, &["--set", "numerics.dt_policy=cfl"], &out);
    check_message(&t, &spec, &["dt collapse", "dt_min", "1.0000e6 m/s"], None);
    check_kept(&out, &spec);
}

/// A 2-rank CFL run of the base case with `spec` injected and `extra` words: its output directory,
/// whether it succeeded, and its text.
fn run_cfl_with(spec: &str, name: &str, extra: &[&str]) -> (std::path::PathBuf, bool, String) {
    let out = common::scratch(name);
    let mut args = base_args(&out);
    args.extend(["--set", "numerics.dt_policy=cfl"].map(String::from));
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(String::as_str).collect();
    let mut cmd = common::command(2, &a);
    cmd.env("MPS_INJECT_FAULT", spec);
    let o = common::run_command(cmd, spec, 120);
    (out, o.status.success(), common::text(&o))
}

/// The run of `spec` completed with one rejected try, at step STEP, whose dt is at most half the one
/// before (times the policy's 1.1 growth bound).
fn check_one_retry(out: &Path, spec: &str) {
    let s = mps_petsc::post::analysis::Series::read_csv(&out.join("series.csv")).unwrap();
    let rejected = s.column("rejected_steps").unwrap();
    let dt = s.column("dt").unwrap();
    let k = STEP as usize;
    assert_eq!(
        rejected.iter().sum::<f64>(),
        1.0,
        "{spec}: rejected tries: {rejected:?}"
    );
    assert_eq!(rejected[k], 1.0, "the kicked step is row {k}: {rejected:?}");
    assert!(
        dt[k] <= 0.55 * dt[k - 1],
        "dt {} after {}",
        dt[k],
        dt[k - 1]
    );
}

/// One fluid particle moved just across the bottom on rank 1, once, at its own slow speed (no Courant
/// violation). With the wall particles in the dynamic stabilisation the guard mirrors it back and the
/// step stands; with mirror walls the crossing rejects the step, which is taken again with half the dt
/// and meets no crossing: one rejected try and no guard activation.
#[test]
fn a_wall_crossing_is_retried_with_mirror_walls() {
    let spec = format!("cross@step={STEP},rank=1");
    let ds = ["--set", "numerics.collision_model=dynamic_stabilization"];
    let guard_sum = |out: &Path| {
        let s = mps_petsc::post::analysis::Series::read_csv(&out.join("series.csv")).unwrap();
        let g = s.column("n_wall_guard").unwrap().iter().sum::<f64>();
        let r = s.column("rejected_steps").unwrap().iter().sum::<f64>();
        (g, r)
    };
    let mut args = ds.to_vec();
    args.extend(["--set", "numerics.ds_walls=particles"]);
    let (out, ok, t) = run_cfl_with(&spec, "fault_cross_particles", &args);
    assert!(ok, "{spec}: the run failed\n{t}");
    let (guarded, rejected) = guard_sum(&out);
    assert!(
        guarded >= 1.0 && rejected == 0.0,
        "particles: guard {guarded}, rejected {rejected}"
    );

    let mut args = ds.to_vec();
    args.extend(["--set", "numerics.ds_walls=mirror"]);
    let (out, ok, t) = run_cfl_with(&spec, "fault_cross_mirror", &args);
    assert!(ok, "{spec}: the retried run failed\n{t}");
    check_one_retry(&out, &spec);
    let (guarded, _) = guard_sum(&out);
    assert_eq!(guarded, 0.0, "mirror: the guard acted");
}

/// With the CFL policy, a step in which a particle moves more than half a spacing (here one particle
/// kicked to 1e3 m/s on rank 1, once) is taken again from the state before it with half the dt: the run
/// completes, the series counts one rejected try at that step, and that step's dt is at most half the
/// one before. With numerics.max_retries = 0 the same kick stops the run with the Courant diagnostic.
#[test]
fn a_courant_violation_is_retried_with_half_the_dt() {
    let spec = format!("kick@step={STEP},rank=1");
    let (out, ok, t) = run_cfl_with(&spec, "fault_kick", &[]);
    assert!(ok, "{spec}: the retried run failed\n{t}");
    check_one_retry(&out, &spec);

    let (_, ok0, t0) = run_cfl_with(&spec, "fault_kick0", &["--set", "numerics.max_retries=0"]);
    assert!(!ok0, "{spec}: exit 0 without retries\n{t0}");
    for w in [
        "moves",
        "spacings in one step",
        "1000.000 m/s",
        &format!("step {STEP}"),
    ] {
        assert!(t0.contains(w), "{spec}: message lacks {w:?}\n{t0}");
    }
}

/// A particle that one step throws through a wall at a speed the step cannot carry (1e3 m/s, 1.5 m below
/// the tank, beyond what the wall guard mirrors back, once) is the step's failure, not the run's: the step is retried with half the dt. A slow
/// particle outside the tank stays a hard failure (`escape_is_detected_on_one_and_two_ranks`).
#[test]
fn a_particle_thrown_through_a_wall_is_retried() {
    let spec = format!("throw@step={STEP},rank=1");
    let (out, ok, t) = run_cfl_with(&spec, "fault_throw", &[]);
    assert!(ok, "{spec}: the retried run failed\n{t}");
    check_one_retry(&out, &spec);
}
