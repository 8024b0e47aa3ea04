//! The distributed run against the serial one (`mpirun -np 2` against one rank), at a tight KSP rtol.
//!
//! Why the bounds can be this tight: every operator of the step is a sum over neighbours whose terms
//! do not depend on the particle order or on which rank holds a neighbour (positions move only after a
//! whole pass), so a decomposition changes only the summation order (round-off, 1e-16 relative) and the
//! PPE solution (within the KSP tolerance, 1e-12 here). Over a few hundred steps those differences stay
//! at the 1e-12 level (measured: phi 2e-18 rad after 300 steps, positions 3e-16 m after 400 dam-break
//! steps; docs/validation.md "Parallel equivalence"). A bound of 1e-9 rad for phi therefore holds with a wide margin and
//! is asserted as is; positions get 1e-9 m (2.5e-7 l0). A missing ghost or a lost migration moves a
//! particle by a whole kernel term and fails these by orders of magnitude.
mod common;

use mps_petsc::io::{read_snapshot, SnapshotOwned};
use mps_petsc::post::analysis::Series;

struct RunOut {
    series: Series,
    last: SnapshotOwned,
    first: SnapshotOwned,
}

fn run(name: &str, np: usize, case: &str, sets: &[&str], extra: &[&str]) -> RunOut {
    let dir = common::scratch(name);
    let mut args = vec!["run", case, "-q", "--out", dir.to_str().unwrap()];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    args.extend_from_slice(extra);
    let out = common::run(np, &args, 300);
    assert!(
        out.status.success(),
        "{name} on {np} ranks failed:\n{}",
        common::text(&out)
    );
    RunOut {
        series: Series::read_csv(&dir.join("series.csv")).expect("series"),
        first: read_snapshot(&dir.join("snapshot_000000.h5")).expect("first snapshot"),
        last: read_snapshot(&dir.join("snapshot_000001.h5")).expect("last snapshot"),
    }
}

/// Snapshot rows sorted by id.
fn by_id(s: &SnapshotOwned) -> Vec<usize> {
    let mut k: Vec<usize> = (0..s.n_particles as usize).collect();
    k.sort_by_key(|&i| s.id[i]);
    k
}

/// Same ids as the reference, each once; returns the largest position difference by id, m.
fn check_ids_and_positions(reference: &SnapshotOwned, other: &SnapshotOwned, what: &str) -> f64 {
    let (ka, kb) = (by_id(reference), by_id(other));
    let ids_a: Vec<u64> = ka.iter().map(|&i| reference.id[i]).collect();
    let ids_b: Vec<u64> = kb.iter().map(|&i| other.id[i]).collect();
    assert!(
        ids_b.windows(2).all(|w| w[0] < w[1]),
        "{what}: duplicate ids in the distributed snapshot"
    );
    assert_eq!(ids_a, ids_b, "{what}: particle id sets differ");
    let dim = reference.dim;
    let mut worst: f64 = 0.0;
    for (&i, &j) in ka.iter().zip(&kb) {
        for a in 0..dim {
            worst =
                worst.max((reference.position[i * dim + a] - other.position[j * dim + a]).abs());
        }
    }
    worst
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "series lengths differ");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The fluid count of every series row equals the initial one, and the snapshots hold every particle.
fn check_counts(r: &RunOut, what: &str) {
    let n = r.series.column("n_fluid").unwrap();
    let fluid0 = r.first.kind.iter().filter(|&&k| k == 0).count() as f64;
    assert!(
        n.iter().all(|&x| x == fluid0),
        "{what}: fluid count changed from {fluid0}"
    );
    assert_eq!(
        r.first.n_particles, r.last.n_particles,
        "{what}: particle count changed"
    );
    let m = r.series.column("ppe_mallocs").unwrap();
    assert!(m.iter().all(|&x| x == 0.0), "{what}: PPE assembly mallocs");
}

const TIGHT: [&str; 2] = ["-ksp_rtol", "1e-12"];

#[test]
fn dam_break_np1_np2_same_particles() {
    let case = "cases/dam_break_2d.toml";
    // 400 steps: the column starts to collapse and particles cross the (rebalanced) cut.
    let sets = ["numerics.end_time=0.04", "output.snapshot_interval=0.04"];
    let a = run("dist_dam_np1", 0, case, &sets, &TIGHT);
    let b = run("dist_dam_np2", 2, case, &sets, &TIGHT);
    check_counts(&a, "dam break np=1");
    check_counts(&b, "dam break np=2");
    let dx = check_ids_and_positions(&a.last, &b.last, "dam break");
    let front = max_abs_diff(
        a.series.column("front_x").unwrap(),
        b.series.column("front_x").unwrap(),
    );
    let migrated: f64 = b.series.column("migrated").unwrap().iter().sum();
    let rebalances = *b.series.column("rebalances").unwrap().last().unwrap();
    println!(
        "dam break, 400 steps: max position difference {dx:.3e} m, front_x {front:.3e} m; np=2: {migrated} migrations, {rebalances} rebalances"
    );
    // All the water starts in the left slab (imbalance 2): the run must rebalance and then migrate.
    assert!(rebalances >= 1.0, "the np=2 dam break never rebalanced");
    assert!(
        migrated > 0.0,
        "no particle crossed a slab cut: migration not exercised"
    );
    assert!(dx < 1e-9, "positions differ by {dx:.3e} m");
    assert!(front < 1e-9, "front_x differs by {front:.3e} m");
}

#[test]
fn antiroll_2d_np1_np2_phi_history() {
    let case = "cases/antiroll_2d.toml";
    // Released from a 5 degree heel: the tank rolls back and the water runs at up to 0.27 m/s.
    let sets = [
        "numerics.l0=0.008",
        "numerics.end_time=0.06",
        "output.snapshot_interval=0.06",
        "motion.initial_phi_deg=5",
    ];
    let a = run("dist_ar_np1", 0, case, &sets, &TIGHT);
    let b = run("dist_ar_np2", 2, case, &sets, &TIGHT);
    // A deliberately imbalanced start: the cut at 0.15 m of 0.9 m puts under 20% of the water on rank 0.
    // It must give the same answer and be rebalanced.
    let mut skew = sets.to_vec();
    skew.extend(["domain.initial_cuts=[0.15]", "domain.rebalance_every=5"]);
    let c = run("dist_ar_np2_skew", 2, case, &skew, &TIGHT);
    for (r, what) in [(&a, "np=1"), (&b, "np=2"), (&c, "np=2 skewed")] {
        check_counts(r, what);
    }
    let phi = a.series.column("phi").unwrap();
    let amp = phi.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (r, what) in [(&b, "np=2"), (&c, "np=2, imbalanced start")] {
        let d = max_abs_diff(phi, r.series.column("phi").unwrap());
        let dq = max_abs_diff(
            a.series.column("q_fluid").unwrap(),
            r.series.column("q_fluid").unwrap(),
        );
        let dx = check_ids_and_positions(&a.last, &r.last, what);
        println!(
            "anti-roll 2D, 300 steps, {what}: max |phi difference| {d:.3e} rad (phi up to {amp:.3e} rad), q_fluid {dq:.3e} N m, positions {dx:.3e} m"
        );
        assert!(d <= 1e-9, "{what}: phi differs by {d:.3e} rad");
        // And relative to the roll itself (measured 2e-16).
        assert!(
            d <= 1e-9 * amp,
            "{what}: phi differs by {d:.3e} rad of {amp:.3e}"
        );
        assert!(dx < 1e-9, "{what}: positions differ by {dx:.3e} m");
    }
    // The skewed start is rebalanced at the first check (step 5) to within the default threshold.
    let imb = c.series.column("imbalance").unwrap();
    let reb = c.series.column("rebalances").unwrap();
    println!(
        "imbalanced start: imbalance {:.3} at step 1, {:.3} at step 6, max {:.3} after; {} rebalance(s)",
        imb[0],
        imb[5],
        imb[5..].iter().fold(0.0f64, |m, &x| m.max(x)),
        reb[reb.len() - 1]
    );
    assert!(
        imb[0] > 1.5,
        "the skewed start is not imbalanced: {}",
        imb[0]
    );
    assert_eq!(reb[4], 0.0, "rebalanced before the first check");
    assert!(reb[5] >= 1.0, "no rebalance at the first check");
    assert!(
        imb[5..].iter().all(|&x| x <= 1.05),
        "imbalance above the 5% threshold after the rebalance: {:?}",
        &imb[5..]
    );
}

#[test]
fn ppe_solution_np1_np2_one_step() {
    // One step: the same system on one and two ranks; the pressures agree to the solver tolerance.
    // BoomerAMG, not the cases' Jacobi: its hierarchy depends on the partition, so the two solves take
    // different paths and meet only at the tolerance. CG stops at a preconditioned residual of rtol |b|;
    // the AMG-preconditioned operator is well conditioned (6-7 iterations to 1e-12), so the solutions
    // differ by a small multiple of rtol. Bound: 100 rtol of the largest pressure (measured: 0.9 rtol).
    let case = "cases/antiroll_2d.toml";
    let sets = ["numerics.l0=0.008", "output.snapshot_interval=2e-4"];
    let extra = [
        "--max-steps",
        "1",
        "-ksp_rtol",
        "1e-12",
        "-pc_type",
        "hypre",
    ];
    let a = run("dist_ppe_np1", 0, case, &sets, &extra);
    let b = run("dist_ppe_np2", 2, case, &sets, &extra);
    let (ka, kb) = (by_id(&a.last), by_id(&b.last));
    assert_eq!(a.last.n_particles, b.last.n_particles);
    let (pa, pb) = (
        a.last.pressure.as_deref().expect("pressure"),
        b.last.pressure.as_deref().expect("pressure"),
    );
    let scale = pa.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let mut worst: f64 = 0.0;
    for (&i, &j) in ka.iter().zip(&kb) {
        assert_eq!(a.last.id[i], b.last.id[j]);
        worst = worst.max((pa[i] - pb[j]).abs());
    }
    let unknowns = a.series.column("ppe_unknowns").unwrap()[0];
    println!(
        "one PPE solve ({unknowns} unknowns): max pressure difference {worst:.3e} Pa of {scale:.1} Pa ({:.2e} relative)",
        worst / scale
    );
    assert!(scale > 100.0, "no hydrostatic pressure: {scale}");
    assert!(
        worst <= 100.0 * 1e-12 * scale,
        "pressures differ by {worst:.3e} Pa"
    );
}

#[test]
fn domain_keys_are_validated() {
    use mps_petsc::config::case::Case;
    let file = "cases/antiroll_2d.toml";
    let text = std::fs::read_to_string(common::repo().join(file)).unwrap();
    let table: &[(&str, &[&str])] = &[
        (
            "domain.rebalance_threshold=-0.1",
            &["domain.rebalance_threshold", "non-negative"],
        ),
        (
            "domain.initial_cuts=[0.5, 0.3]",
            &["domain.initial_cuts", "increase"],
        ),
        (
            "domain.initial_cuts=[1.2]",
            &["domain.initial_cuts", "inside the tank"],
        ),
        (
            "domain.slabs=4",
            &["unknown key", "slabs", "expected one of"],
        ),
    ];
    for (set, words) in table {
        let e = Case::from_str_with(
            &text,
            file,
            &common::repo().join("cases"),
            &[set.to_string()],
        )
        .map(|_| ())
        .expect_err(set)
        .to_string();
        for w in words.iter().chain(&[file]) {
            assert!(e.contains(w), "--set {set}: message {e:?} lacks {w:?}");
        }
    }
    // Known only at run time: the number of cuts against the number of ranks. Both ranks must exit
    // (no hang) with an error naming the file and the key.
    let dir = common::scratch("dist_bad_cuts");
    let args = [
        "run",
        file,
        "-q",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        "numerics.l0=0.008",
        "--set",
        "domain.initial_cuts=[0.2, 0.4]",
        "--max-steps",
        "2",
    ];
    let out = common::run(2, &args, 120);
    let t = common::text(&out);
    assert!(
        !out.status.success(),
        "two cuts on two ranks were accepted:\n{t}"
    );
    assert!(
        t.contains("domain.initial_cuts")
            && t.contains(file)
            && t.contains("2 cut(s) given for 2 rank(s)"),
        "unclear error:\n{t}"
    );
    assert!(!t.contains("panicked"), "panic:\n{t}");
}
