//! The fluid moment of a small forced roll against linear potential-flow theory
//! (`mps_petsc::tank::linear_sloshing`, modal theory of the rolling rectangular tank). This is the dynamic
//! check of the moving walls, the PPE and the wall moment together; the static heel test only checks the
//! hydrostatics.
//!
//! The 2D TC9 tank (0.9 m, 92 mm of water, axis 0.47 m above the bottom, l0 = 4 mm, 2 ranks) rolls
//! phi = 0.5 deg sin(2.6 t), the amplitude ramped in by 0.5 (1 - cos(pi t / 2)) over the first 2 s. Both
//! the particle run and theory start from rest, so both carry the first mode's free oscillation. Over
//! 2-6.83 s (two forcing periods) each moment is fitted with a forced harmonic at 2.6 rad/s and a free one
//! at the first mode's frequency. Bounds: the forced harmonic within 12% in amplitude and 8 deg in
//! phase. Measured: ratio 0.942 and -4.5 deg. The same roll with the side walls' Stokes
//! layers on gives 0.920 and -3.1 deg at 4 mm, 0.863 and -1.6 deg at 6 mm (90 mm of water), 0.773 and
//! -4.3 deg at 8 mm (88 mm, a 0.904 m lattice): the wave at the wall, about 11 mm, is under 1.5 spacings
//! at 8 mm, and the error falls as l0 shrinks. The free oscillation left by the ramp and the 50 ms running
//! mean of the moment against theory's curve are printed, not asserted: the free part's amplitude hangs
//! on damping accumulated over several periods (0.705 of theory here, 0.864 with the side walls), and
//! the curve's RMS difference (19.3%) mixes both.
mod common;

use mps_petsc::config::case::Case;
use mps_petsc::post::analysis::Series;
use mps_petsc::tank::linear_sloshing::{tank_water, LinearSloshing};
use nalgebra::{DMatrix, DVector};

const OMEGA: f64 = 2.6;
const AMPLITUDE_DEG: f64 = 0.5;
const RAMP_S: f64 = 2.0;

/// The ramped sine as a roll table (t, deg, deg/s) at 1 ms.
fn write_roll_table(path: &std::path::Path) {
    let mut text = String::from("t,phi_deg,phi_rate_deg_s\n");
    for i in 0..=8000 {
        let t = i as f64 * 1e-3;
        let (s, sd) = if t < RAMP_S {
            let a = std::f64::consts::PI / RAMP_S;
            (0.5 * (1.0 - (a * t).cos()), 0.5 * a * (a * t).sin())
        } else {
            (1.0, 0.0)
        };
        let phi = AMPLITUDE_DEG * (OMEGA * t).sin() * s;
        let rate = AMPLITUDE_DEG * (OMEGA * (OMEGA * t).cos() * s + (OMEGA * t).sin() * sd);
        text.push_str(&format!("{t:.3},{phi:.9},{rate:.9}\n"));
    }
    std::fs::write(path, text).unwrap();
}

/// Least-squares fit of q over the window: a forced harmonic at OMEGA and a free one at w1, plus a
/// constant. Returns the two complex amplitudes as (re, im) = (cos, sin) coefficients.
fn harmonics(t: &[f64], q: &[f64], w1: f64, t0: f64, t1: f64) -> ([f64; 2], [f64; 2]) {
    let idx: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= t0 && t[i] < t1).collect();
    let a = DMatrix::from_fn(idx.len(), 5, |r, c| {
        let t = t[idx[r]];
        match c {
            0 => (OMEGA * t).cos(),
            1 => (OMEGA * t).sin(),
            2 => (w1 * t).cos(),
            3 => (w1 * t).sin(),
            _ => 1.0,
        }
    });
    let b = DVector::from_iterator(idx.len(), idx.iter().map(|&i| q[i]));
    let x = a.svd(true, true).solve(&b, 1e-12).unwrap();
    ([x[0], x[1]], [x[2], x[3]])
}

fn amp(c: [f64; 2]) -> f64 {
    c[0].hypot(c[1])
}

fn phase_deg(c: [f64; 2]) -> f64 {
    c[1].atan2(c[0]).to_degrees()
}

#[test]
fn small_forced_roll_moment_matches_linear_theory() {
    forced_roll_against_theory("linear_roll", &[]);
}

/// The SPS eddy viscosity at the literature's Cs = 0.1 acts where the strain is high: on this gentle
/// roll the forced harmonic must stay within the same bounds (docs/validation.md "Breaking-bore losses").
#[test]
fn small_forced_roll_with_the_sps_model_matches_linear_theory() {
    forced_roll_against_theory("linear_roll_sps", &["--set", "fluid.turbulence=\"sps\""]);
}

/// Runs the ramped forced roll with `extra` arguments and asserts the bounds of the module doc.
fn forced_roll_against_theory(name: &str, extra: &[&str]) {
    let out = common::scratch(name);
    std::fs::create_dir_all(&out).unwrap();
    let table = out.join("roll.csv");
    write_roll_table(&table);
    let file = format!("motion.prescribed.file={}", table.display());
    let out_s = out.to_str().unwrap();
    let args: Vec<&str> = [
        "run",
        "cases/forced_roll_measured_2d.toml",
        "-q",
        "--out",
        out_s,
        "--set",
        &file,
        "--set",
        "fluid.side_walls=\"none\"",
        "--set",
        "numerics.end_time=6.9",
        "--set",
        "output.snapshot_interval=0",
    ]
    .into_iter()
    .chain(extra.iter().copied())
    .collect();
    let o = common::run(2, &args, 1800);
    assert!(o.status.success(), "{}", common::text(&o));
    let s = Series::read_csv(&out.join("series.csv")).unwrap();
    let (t, q) = (s.column("t").unwrap(), s.column("q_fluid").unwrap());
    let (phi, acc) = (s.column("phi").unwrap(), s.column("phi_ddot").unwrap());

    // Theory along the run's own roll samples; its modal damping (0.8%) is the laminar layers' estimate.
    let case = Case::load(
        &common::repo().join("cases/forced_roll_measured_2d.toml"),
        &[],
    )
    .unwrap();
    let tank = tank_water(&case).unwrap();
    let model = LinearSloshing::new(&tank, 40, 0.008);
    let dt = t[1] - t[0];
    // The series starts after the first step; theory starts from rest one step earlier.
    let mut phi0 = vec![0.0];
    phi0.extend_from_slice(phi);
    let mut acc0 = vec![0.0];
    acc0.extend_from_slice(acc);
    let theory = model.forced_moment(dt, &phi0, &acc0)[1..].to_vec();

    let w1 = model.natural_frequency(0);
    let t1 = 2.0 + 2.0 * 2.0 * std::f64::consts::PI / OMEGA;
    let (fr, nr) = harmonics(t, q, w1, 2.0, t1);
    let (fl, nl) = harmonics(t, &theory, w1, 2.0, t1);
    let forced_ratio = amp(fr) / amp(fl);
    let mut dphase = phase_deg(fr) - phase_deg(fl);
    dphase -= 360.0 * (dphase / 360.0).round();
    let free_ratio = amp(nr) / amp(nl);

    // 50 ms running mean of the particle moment against theory's curve.
    let half = (0.025 / dt).round() as usize;
    let (mut se, mut sl) = (0.0, 0.0);
    for i in 0..t.len() {
        if t[i] < 2.0 || t[i] >= t1 || i < half || i + half >= t.len() {
            continue;
        }
        let mean = q[i - half..=i + half].iter().sum::<f64>() / (2 * half + 1) as f64;
        se += (mean - theory[i]).powi(2);
        sl += theory[i] * theory[i];
    }
    let rms = (se / sl).sqrt();
    println!(
        "forced harmonic: run {:.4} N m at {:.1} deg, theory {:.4} at {:.1} (ratio {forced_ratio:.3}, {dphase:+.1} deg); \
         free (w1 = {w1:.3}): run {:.4}, theory {:.4} (ratio {free_ratio:.3}); smoothed moment RMS off theory {:.1}%",
        amp(fr),
        phase_deg(fr),
        amp(fl),
        phase_deg(fl),
        amp(nr),
        amp(nl),
        100.0 * rms
    );
    assert!(
        (forced_ratio - 1.0).abs() <= 0.12,
        "forced amplitude ratio {forced_ratio}"
    );
    assert!(dphase.abs() <= 8.0, "forced phase off by {dphase} deg");
}
