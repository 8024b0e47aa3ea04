//! Identification of the structure model from an empty-tank roll record (docs/validation.md "The
//! structure model's share"). The roll equation without water,
//!
//! ```text
//! I0 phi'' - g S_G sin(phi) + K sgn(phi') + B phi' = -(m xi^2 phi'' + 2 m xi xi' phi' + m g xi cos(phi))
//! ```
//!
//! is linear in (I0, S_G, K, B). An equation-error least-squares fit over the record's smoothed
//! derivatives gives a first estimate; a Levenberg-Marquardt output-error fit then minimises the RMS
//! of the simulated roll against the measured one, which is what the roll's use asks of the model.

use crate::base::excitation::Excitation;
use crate::tank::roll::{moments, savitzky_golay, RollIntegrator, RollParams, RollState};
use nalgebra::{Matrix4, Vector4};

/// The identified parameters, in the order I0 (kg m2), S_G (kg m), K (N m), B (N m s).
pub type Structure = [f64; 4];

/// The four parameters of `p` as a [`Structure`].
pub fn structure_of(p: &RollParams) -> Structure {
    [
        p.inertia_kg_m2,
        p.static_moment_kg_m,
        p.friction_moment_n_m,
        p.linear_damping_n_m_s,
    ]
}

/// `base` with the four structure parameters replaced by `s`.
pub fn with_structure(base: &RollParams, s: &Structure) -> RollParams {
    RollParams {
        inertia_kg_m2: s[0],
        static_moment_kg_m: s[1],
        friction_moment_n_m: s[2],
        linear_damping_n_m_s: s[3],
        ..*base
    }
}

/// The roll (rad) the equation without water gives at the record's times `t`, from rest at t[0], with
/// RK4 steps of at most `h_max` s landing on every sample.
pub fn simulate(p: &RollParams, slider: &Excitation, t: &[f64], h_max: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    let Some(&t0) = t.first() else {
        return out;
    };
    let mut roll = RollIntegrator::new(*p, RollState::default(), t0);
    out.push(0.0);
    for w in t.windows(2) {
        let dt = w[1] - w[0];
        let n = (dt / h_max).ceil().max(1.0) as usize;
        roll.advance(dt, n, 0.0, slider);
        out.push(roll.state().phi);
    }
    out
}

/// RMS of `a - b` (same units).
pub fn rms(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()).max(1);
    (a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>() / n as f64).sqrt()
}

/// Equation-error least squares over the samples with a full smoothing window (+-`half_width`).
/// None when the record is not uniformly sampled or the normal equations are singular.
pub fn equation_error_fit(
    base: &RollParams,
    slider: &Excitation,
    t: &[f64],
    phi: &[f64],
    half_width: usize,
) -> Option<Structure> {
    let fits = savitzky_golay(t, phi, half_width)?;
    let (g, m, eps) = (
        base.gravity_m_s2,
        base.slider_mass_kg,
        base.sign_smoothing_rad_s,
    );
    let mut ata = Matrix4::<f64>::zeros();
    let mut atb = Vector4::<f64>::zeros();
    for f in &fits {
        let s = slider.eval(t[f.i]);
        let row = Vector4::new(f.accel, -g * f.value.sin(), (f.rate / eps).tanh(), f.rate);
        let rhs = -(m * s.xi * s.xi * f.accel
            + 2.0 * m * s.xi * s.xi_dot * f.rate
            + m * g * s.xi * f.value.cos());
        ata += row * row.transpose();
        atb += row * rhs;
    }
    let x = ata.cholesky()?.solve(&atb);
    Some([x[0], x[1], x[2], x[3]])
}

/// The output-error fit's result.
#[derive(Debug, Clone)]
pub struct OutputErrorFit {
    pub structure: Structure,
    /// RMS of the simulated against the measured roll (rad).
    pub rms_rad: f64,
    pub iterations: usize,
    /// Standard errors from sigma^2 (J^T J)^-1, as if the residuals were independent; they are not
    /// (a model misfit is smooth), so these are lower bounds.
    pub std_error: Structure,
    /// Correlation of the estimates of I0 and S_G.
    pub corr_i0_sg: f64,
}

/// Central-difference columns of the Jacobian of `residual` at `s`, each scaled by `scale[k]` (the
/// derivative with respect to s_k / scale_k), so the Levenberg-Marquardt damping is unit-free.
fn scaled_jacobian(
    residual: &impl Fn(&Structure) -> Vec<f64>,
    s: &Structure,
    scale: &Structure,
) -> Vec<Vec<f64>> {
    (0..4)
        .map(|k| {
            let h = 1e-5 * scale[k];
            let (mut up, mut dn) = (*s, *s);
            up[k] += h;
            dn[k] -= h;
            let (ru, rd) = (residual(&up), residual(&dn));
            ru.iter()
                .zip(&rd)
                .map(|(a, b)| (a - b) / (2.0 * h) * scale[k])
                .collect()
        })
        .collect()
}

/// J^T J and J^T r of the Jacobian columns `cols`.
fn normal_equations(cols: &[Vec<f64>], r: &[f64]) -> (Matrix4<f64>, Vector4<f64>) {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let jtj = Matrix4::from_fn(|a, b| dot(&cols[a], &cols[b]));
    let jtr = Vector4::from_fn(|a, _| dot(&cols[a], r));
    (jtj, jtr)
}

/// Levenberg-Marquardt on the roll's residual `simulate - phi`, from `start`, with central-difference
/// Jacobians. None when the normal equations become singular.
pub fn output_error_fit(
    base: &RollParams,
    slider: &Excitation,
    t: &[f64],
    phi: &[f64],
    start: &Structure,
    h_max: f64,
) -> Option<OutputErrorFit> {
    let residual = |s: &Structure| -> Vec<f64> {
        let sim = simulate(&with_structure(base, s), slider, t, h_max);
        sim.iter().zip(phi).map(|(a, b)| a - b).collect()
    };
    let cost = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    let scale_of = |s: &Structure| -> Structure { std::array::from_fn(|k| s[k].abs().max(1e-3)) };
    let mut s = *start;
    let mut r = residual(&s);
    let mut c = cost(&r);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for it in 1..=60 {
        iterations = it;
        let scale = scale_of(&s);
        let (jtj, jtr) = normal_equations(&scaled_jacobian(&residual, &s, &scale), &r);
        let mut improved = false;
        for _ in 0..12 {
            let mut lhs = jtj;
            for k in 0..4 {
                lhs[(k, k)] *= 1.0 + lambda;
            }
            let step = lhs.cholesky()?.solve(&(-jtr));
            let trial: Structure = std::array::from_fn(|k| s[k] + step[k] * scale[k]);
            let rt = residual(&trial);
            let ct = cost(&rt);
            if ct < c {
                let rel = (c - ct) / c;
                s = trial;
                r = rt;
                c = ct;
                lambda = (lambda / 3.0).max(1e-9);
                improved = rel > 1e-12;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    // Covariance at the final point: with J = Js D (D the scales), (J^T J)^-1 = D (Js^T Js)^-1 D.
    let scale = scale_of(&s);
    let (jtj, _) = normal_equations(&scaled_jacobian(&residual, &s, &scale), &r);
    let n = r.len();
    let sigma2 = c / (n.saturating_sub(4).max(1)) as f64;
    let inv = jtj.try_inverse()?;
    let cov = Matrix4::from_fn(|a, b| inv[(a, b)] * scale[a] * scale[b] * sigma2);
    let std_error: Structure = std::array::from_fn(|k| cov[(k, k)].max(0.0).sqrt());
    let corr_i0_sg = cov[(0, 1)] / (std_error[0] * std_error[1]);
    Some(OutputErrorFit {
        structure: s,
        rms_rad: (c / n.max(1) as f64).sqrt(),
        iterations,
        std_error,
        corr_i0_sg,
    })
}

/// The undamped natural frequency sqrt(g |S_G| / I0) of the empty structure (rad/s).
pub fn natural_frequency(p: &RollParams) -> f64 {
    (p.gravity_m_s2 * p.static_moment_kg_m.abs() / p.inertia_kg_m2).sqrt()
}

/// The linearised damping ratio B / (2 sqrt(g |S_G| I0)) of the empty structure.
pub fn damping_ratio(p: &RollParams) -> f64 {
    p.linear_damping_n_m_s
        / (2.0 * (p.gravity_m_s2 * p.static_moment_kg_m.abs() * p.inertia_kg_m2).sqrt())
}

/// The roll's acceleration residual of the model at the record's smoothed samples, for reports.
pub fn equation_residual_rms(
    p: &RollParams,
    slider: &Excitation,
    t: &[f64],
    phi: &[f64],
    half_width: usize,
) -> Option<f64> {
    let fits = savitzky_golay(t, phi, half_width)?;
    let sum: f64 = fits
        .iter()
        .map(|f| {
            let st = RollState {
                phi: f.value,
                phi_dot: f.rate,
            };
            let e = moments(p, &st, slider.eval(t[f.i]), 0.0).phi_ddot - f.accel;
            e * e
        })
        .sum();
    Some((sum / fits.len().max(1) as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::excitation::SliderTable;

    /// A slider that holds two frequencies, near and off the structure's resonance, so that the
    /// record holds information on both the inertia and the restoring moment.
    fn two_tone_slider(t_end: f64) -> Excitation {
        let times: Vec<f64> = (0..=(t_end * 1000.0) as usize)
            .map(|k| k as f64 * 1e-3)
            .collect();
        let (a1, w1, a2, w2) = (0.03, 3.0, 0.02, 4.4);
        let xi = times
            .iter()
            .map(|t| -a1 * (w1 * t).sin() - a2 * (w2 * t).sin())
            .collect();
        let xi_dot = times
            .iter()
            .map(|t| -a1 * w1 * (w1 * t).cos() - a2 * w2 * (w2 * t).cos())
            .collect();
        Excitation::Table(SliderTable::new(times, xi, xi_dot).unwrap())
    }

    /// A synthetic empty-tank record from known parameters, with deterministic measurement noise of
    /// 0.02 deg (the record's resolution is about 0.01 deg).
    fn synthetic(truth: &RollParams, slider: &Excitation, t_end: f64) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=(t_end * 1000.0) as usize)
            .map(|k| k as f64 * 1e-3)
            .collect();
        let mut phi = simulate(truth, slider, &t, 1e-3);
        let mut x: u64 = 12345;
        for v in &mut phi {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            *v += 0.02f64.to_radians() * 2.0 * u;
        }
        (t, phi)
    }

    #[test]
    fn output_error_fit_recovers_known_structure() {
        let published = RollParams::tc9();
        let truth = with_structure(&published, &[25.0, -27.5, 0.70, 0.50]);
        let slider = two_tone_slider(20.0);
        let (t, phi) = synthetic(&truth, &slider, 20.0);
        let start = equation_error_fit(&published, &slider, &t, &phi, 25).unwrap();
        let fit = output_error_fit(&published, &slider, &t, &phi, &start, 1e-3).unwrap();
        let want = structure_of(&truth);
        // Relative tolerances: the inertia and static moment within 0.5%, friction and damping
        // within 5% (they carry less of the roll).
        for (k, tol) in [0.005, 0.005, 0.05, 0.05].iter().enumerate() {
            let rel = (fit.structure[k] - want[k]) / want[k];
            assert!(
                rel.abs() < *tol,
                "parameter {k}: {} against {} ({rel:+.4})",
                fit.structure[k],
                want[k]
            );
        }
        // The residual is the added noise (uniform, 0.02 deg half-width: RMS 0.0115 deg).
        assert!(
            fit.rms_rad.to_degrees() < 0.013,
            "{}",
            fit.rms_rad.to_degrees()
        );
    }

    #[test]
    fn equation_error_fit_is_close_on_a_clean_record() {
        let published = RollParams::tc9();
        let truth = with_structure(&published, &[25.0, -27.5, 0.70, 0.50]);
        let slider = two_tone_slider(20.0);
        let t: Vec<f64> = (0..=20000).map(|k| k as f64 * 1e-3).collect();
        let phi = simulate(&truth, &slider, &t, 1e-3);
        let s = equation_error_fit(&published, &slider, &t, &phi, 25).unwrap();
        let want = structure_of(&truth);
        for k in 0..2 {
            assert!(((s[k] - want[k]) / want[k]).abs() < 0.01, "{k}: {}", s[k]);
        }
    }
}
