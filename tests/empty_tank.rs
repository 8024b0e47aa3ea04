//! The empty tank through the product path (`mps-petsc run cases/empty_tank.toml`): the roll equation alone,
//! driven by the measured slider record, against the measured empty-tank roll (SPHERIC Test 9).
//! METHOD.md: an independent integration reaches 0.37 deg RMS over 31.5 s; the bound is 0.5 deg.
mod common;

use mps_petsc::analysis::{peak_error, rms_error, Series};

#[test]
fn empty_tank_matches_measured_roll() {
    let out_dir = common::scratch("empty_tank");
    let out = common::run(
        0,
        &[
            "run",
            "cases/empty_tank.toml",
            "-q",
            "--out",
            out_dir.to_str().unwrap(),
        ],
        120,
    );
    assert!(out.status.success(), "{}", common::text(&out));
    let s = Series::read_csv(&out_dir.join("series.csv")).unwrap();
    let t = s.column("t").unwrap();
    let phi: Vec<f64> = s
        .column("phi")
        .unwrap()
        .iter()
        .map(|p| p.to_degrees())
        .collect();
    // No fluid: no PPE and no particles.
    assert!(s
        .column("ppe_iterations")
        .unwrap()
        .iter()
        .all(|&v| v == 0.0));
    assert!(s.column("n_fluid").unwrap().iter().all(|&v| v == 0.0));
    let e = Series::read_csv(&common::repo().join("cases/data/tc9_a100_water_empty.csv")).unwrap();
    let (te, ye) = (
        e.column("t_s").unwrap(),
        e.column("roll_empty_deg").unwrap(),
    );
    let rms = rms_error(t, &phi, te, ye, 0.0, 31.5);
    let (run_peak, exp_peak, rel) = peak_error(t, &phi, te, ye, 25.0, 31.5);
    println!(
        "empty tank: RMS {rms:.3} deg; peak {run_peak:.2} vs {exp_peak:.2} deg ({:+.1}%)",
        100.0 * rel
    );
    assert!(rms <= 0.5, "RMS {rms} deg above 0.5");
    assert!(rel.abs() <= 0.05, "peak error {rel}");
}
