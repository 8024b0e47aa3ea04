//! `mps-petsc identify`: the structure model (I0, S_G, K, B) fitted to an empty-tank roll record
//! (`tank::identify`), reported against the case's own parameters, with the roll of each written to
//! OUT/identified_roll.csv and plotted.

use crate::base::table::TableWriter;
use crate::post::analysis::{peak_error, plot_roll, positive_peaks, Curve, Series};
use crate::tank::identify::{
    damping_ratio, equation_error_fit, equation_residual_rms, natural_frequency, output_error_fit,
    rms, simulate, structure_of, with_structure, Structure,
};
use crate::tank::roll::RollParams;
use anyhow::{bail, Context};
use std::path::PathBuf;

/// See `mps-petsc identify --help`.
#[derive(Debug, Clone)]
pub struct IdentifyRequest {
    pub case: PathBuf,
    pub set: Vec<String>,
    pub experiment: PathBuf,
    pub experiment_column: String,
    pub out: PathBuf,
}

/// +-100 samples (0.1 s of the record's 1 ms sampling) for the equation-error derivatives: +-25 leaves
/// phi'' so noisy that the fit's inertia collapses to 1.9 kg m2; a quadratic over +-0.1 s biases phi''
/// at 3.26 rad/s by about 1%.
const HALF_WIDTH: usize = 100;
/// RK4 step of the output-error simulations (the record's sampling).
const H_MAX: f64 = 1e-3;

struct Row {
    name: &'static str,
    params: RollParams,
    roll: Vec<f64>,
}

pub fn identify(req: &IdentifyRequest) -> anyhow::Result<()> {
    let c = crate::config::case::Case::load(&req.case, &req.set)?;
    let (published, slider) = crate::tank::motion::roll_model(&c)
        .with_context(|| format!("identify: {}", req.case.display()))?;
    let e = Series::read_csv(&req.experiment)?;
    let te_all = e.column("t_s")?;
    let ye_all = e.column(&req.experiment_column)?;
    let t_stop = slider
        .end_time()
        .unwrap_or(f64::INFINITY)
        .min(c.numerics.end_time);
    let n = te_all.iter().take_while(|t| **t <= t_stop + 1e-9).count();
    if n < 1000 {
        bail!(
            "{}: {} samples up to t = {t_stop} s (the case's end_time and slider record); identification needs a record of several periods",
            req.experiment.display(),
            n
        );
    }
    let t = &te_all[..n];
    let phi_deg = &ye_all[..n];
    if let Some(k) = phi_deg.iter().position(|v| !v.is_finite()) {
        bail!(
            "{}: column {} has no number at t = {} s",
            req.experiment.display(),
            req.experiment_column,
            t[k]
        );
    }
    let phi: Vec<f64> = phi_deg.iter().map(|d| d.to_radians()).collect();
    let eq = equation_error_fit(&published, &slider, t, &phi, HALF_WIDTH).with_context(|| {
        format!(
            "{}: the equation-error fit needs a uniformly sampled record with a non-singular normal matrix",
            req.experiment.display()
        )
    })?;
    let start: Structure = if eq.iter().all(|v| v.is_finite()) && eq[0] > 0.0 {
        eq
    } else {
        structure_of(&published)
    };
    let oe = output_error_fit(&published, &slider, t, &phi, &start, H_MAX)
        .context("identify: the output-error fit's normal matrix became singular")?;
    let rows = [
        ("case", published),
        ("equation error", with_structure(&published, &eq)),
        ("output error", with_structure(&published, &oe.structure)),
    ]
    .map(|(name, params)| Row {
        name,
        roll: simulate(&params, &slider, t, H_MAX),
        params,
    });

    let omega = 3.26;
    let t_from = (t[n - 1] - 5.0 * std::f64::consts::TAU / omega).max(0.0);
    println!(
        "record: {} [{}], {} samples, t = {:.3}..{:.3} s; case {}",
        req.experiment.display(),
        req.experiment_column,
        n,
        t[0],
        t[n - 1],
        req.case.display()
    );
    println!(
        "| parameters | I0 (kg m2) | S_G (kg m) | K (N m) | B (N m s) | w0 (rad/s) | B / (2 sqrt(g |S_G| I0)) | roll RMS (deg) | peak, last 5 periods (deg) | acceleration residual (rad/s2) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let yd: Vec<f64> = phi_deg.to_vec();
    for r in &rows {
        let s = structure_of(&r.params);
        let deg: Vec<f64> = r.roll.iter().map(|v| v.to_degrees()).collect();
        let (pk, pe, rel) = peak_error(t, &deg, t, &yd, t_from, t[n - 1]);
        let res =
            equation_residual_rms(&r.params, &slider, t, &phi, HALF_WIDTH).unwrap_or(f64::NAN);
        println!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.5} | {:.3} | {:.2} ({:+.1}% of {:.2}) | {:.4} |",
            r.name,
            s[0],
            s[1],
            s[2],
            s[3],
            natural_frequency(&r.params),
            damping_ratio(&r.params),
            rms(&r.roll, &phi).to_degrees(),
            pk,
            100.0 * rel,
            pe,
            res
        );
    }
    println!(
        "output-error fit: {} Levenberg-Marquardt iterations; standard errors (independent-residual bound) I0 {:.2e}, S_G {:.2e}, K {:.2e}, B {:.2e}; correlation of I0 and S_G {:.4}",
        oe.iterations, oe.std_error[0], oe.std_error[1], oe.std_error[2], oe.std_error[3], oe.corr_i0_sg
    );
    let peaks = |y: &[f64]| -> String {
        positive_peaks(t, y, 0.5 * std::f64::consts::TAU / omega)
            .iter()
            .map(|(_, v)| format!("{v:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("measured peaks (deg): {}", peaks(&yd));
    for r in &rows {
        let deg: Vec<f64> = r.roll.iter().map(|v| v.to_degrees()).collect();
        println!("{} peaks (deg): {}", r.name, peaks(&deg));
    }
    let s = oe.structure;
    println!(
        "use: --set roll.inertia={:.5} --set roll.static_moment={:.5} --set roll.friction_moment={:.5} --set roll.linear_damping={:.5}",
        s[0], s[1], s[2], s[3]
    );

    std::fs::create_dir_all(&req.out)
        .with_context(|| format!("cannot create {}", req.out.display()))?;
    let csv = req.out.join("identified_roll.csv");
    let mut w = TableWriter::create(
        &csv,
        &["mps-petsc identify: empty-tank roll, measured and by the structure model's parameter sets"],
        &["t_s", "measured_deg", "case_deg", "equation_error_deg", "output_error_deg"],
    )?;
    for k in 0..n {
        w.row(&[
            t[k],
            phi_deg[k],
            rows[0].roll[k].to_degrees(),
            rows[1].roll[k].to_degrees(),
            rows[2].roll[k].to_degrees(),
        ])?;
    }
    w.flush()?;
    let mut curves = vec![Curve::line("measured", t.to_vec(), yd.clone())];
    for r in rows.iter().filter(|r| r.name != "equation error") {
        curves.push(Curve::line(
            format!("{} parameters", r.name),
            t.to_vec(),
            r.roll.iter().map(|v| v.to_degrees()).collect(),
        ));
    }
    let stem = req.out.join("identified_roll");
    plot_roll(
        &stem,
        &curves,
        "Empty tank: measured roll and the structure model",
    )?;
    println!("wrote {} and {}.png", csv.display(), stem.display());
    Ok(())
}
