//! The empty tank through the product path (`mps-petsc run cases/empty_tank.toml`): the roll equation alone,
//! driven by the measured slider record, against the measured empty-tank roll (SPHERIC Test 9).
//! An independent integration reaches 0.37 deg RMS over 31.5 s; the bound is 0.5 deg.
mod common;

use mps_petsc::post::analysis::{peak_error, rms_error, Series};

/// `mps-petsc run cases/empty_tank.toml` into a fresh scratch directory, which it returns.
fn run_empty_tank(name: &str) -> std::path::PathBuf {
    let out_dir = common::scratch(name);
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
    out_dir
}

#[test]
fn empty_tank_matches_measured_roll() {
    let out_dir = run_empty_tank("empty_tank");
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

/// The structure model inverted: the fluid moment the measured *empty* roll implies through the roll
/// equation (`roll::implied_fluid_moment`) is the model's own misfit, and must stay far below the 3-4 N m
/// the water record implies. Measured 0.07-0.24 N m per two-period window; bound 0.3 N m. Also checks
/// that `analyze --case` prints the window table.
#[test]
fn structure_model_misfit_on_the_empty_record_is_small() {
    use mps_petsc::post::analysis::fit_fundamental;
    let case =
        mps_petsc::config::case::Case::load(&common::repo().join("cases/empty_tank.toml"), &[])
            .unwrap();
    let (params, slider) = mps_petsc::tank::motion::roll_model(&case).unwrap();
    let e = Series::read_csv(&common::repo().join("cases/data/tc9_a100_water_empty.csv")).unwrap();
    let t = e.column("t_s").unwrap();
    let (xi, xi_dot): (Vec<f64>, Vec<f64>) = t
        .iter()
        .map(|&x| {
            let s = slider.eval(x);
            (s.xi, s.xi_dot)
        })
        .unzip();
    let implied = |col: &str| {
        let phi: Vec<f64> = e
            .column(col)
            .unwrap()
            .iter()
            .map(|d| d.to_radians())
            .collect();
        let q = mps_petsc::tank::roll::implied_fluid_moment(&params, t, &phi, &xi, &xi_dot, 25)
            .unwrap();
        q.into_iter().unzip::<f64, f64, Vec<f64>, Vec<f64>>()
    };
    let (te, qe) = implied("roll_empty_deg");
    let (tw, qw) = implied("roll_water_deg");
    let period = std::f64::consts::TAU / 3.209;
    let mut a = 2.0 * period;
    while a + 2.0 * period < 31.0 {
        let empty = fit_fundamental(&te, &qe, 3.209, a, a + 2.0 * period).amplitude;
        let water = fit_fundamental(&tw, &qw, 3.209, a, a + 2.0 * period).amplitude;
        println!("{a:5.1} s: implied moment empty {empty:.3} N m, water {water:.3} N m");
        assert!(empty < 0.3, "misfit {empty} N m at {a} s");
        assert!(water > 2.5, "water moment {water} N m at {a} s");
        a += 2.0 * period;
    }

    let out_dir = run_empty_tank("empty_tank_case_table");
    let o = common::run(
        0,
        &[
            "analyze",
            out_dir.to_str().unwrap(),
            "--experiment",
            "cases/data/tc9_a100_water_empty.csv",
            "--experiment-column",
            "roll_water_deg",
            "--case",
            "cases/empty_tank.toml",
        ],
        120,
    );
    let text = common::text(&o);
    assert!(o.status.success(), "{text}");
    assert!(text.contains("lag behind roll run / exp"), "{text}");
    assert!(text.contains("27.4- 31.3"), "{text}");
}

/// `mps-petsc identify`: the structure model fitted to the empty record alone. The output-error fit
/// reaches 0.054 deg RMS against the published parameters' 0.365 deg; the bound is 0.1 deg and at most a
/// third of the published parameters' misfit. A missing record column is named in the error.
#[test]
fn identified_structure_fits_the_empty_record() {
    let dir = common::scratch("identify");
    let out = common::run(
        0,
        &[
            "identify",
            "cases/empty_tank.toml",
            "--experiment",
            "cases/data/tc9_a100_water_empty.csv",
            "--out",
            dir.to_str().unwrap(),
        ],
        120,
    );
    assert!(out.status.success(), "{}", common::text(&out));
    let s = Series::read_csv(&dir.join("identified_roll.csv")).unwrap();
    let m = s.column("measured_deg").unwrap();
    let rms = |col: &str| {
        let y = s.column(col).unwrap();
        (y.iter().zip(m).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / m.len() as f64).sqrt()
    };
    let (fitted, published) = (rms("output_error_deg"), rms("case_deg"));
    println!("identify: roll RMS {fitted:.3} deg (published parameters {published:.3} deg)");
    assert!(fitted <= 0.1, "identified roll RMS {fitted} deg above 0.1");
    assert!(fitted <= published / 3.0, "{fitted} against {published}");

    let bad = common::run(
        0,
        &[
            "identify",
            "cases/empty_tank.toml",
            "--experiment",
            "cases/data/tc9_a100_water_empty.csv",
            "--experiment-column",
            "roll_nothing_deg",
            "--out",
            dir.to_str().unwrap(),
        ],
        60,
    );
    let text = common::text(&bad);
    assert!(!bad.status.success());
    assert!(
        text.contains("roll_nothing_deg") && text.contains("tc9_a100_water_empty.csv"),
        "{text}"
    );
}
