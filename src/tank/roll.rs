//! Roll equation of the SPHERIC Test 9 tank (docs/method.md "The rig"), roll angle `phi` counter-clockwise
//! positive:
//!
//! ```text
//! (I0 + m xi^2) phi'' + 2 m xi xi' phi' - g S_G sin(phi) + m g xi cos(phi) = Q_damp + Q_fluid
//! Q_damp = -K sgn(phi') - B phi',   sgn(x) = tanh(x / eps)
//! ```
//!
//! integrated with classical RK4, the fluid moment held constant over a fluid time step.

use crate::base::excitation::{Excitation, SliderState};

/// Structure and slider parameters, SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RollParams {
    /// I0: moment of inertia of the empty structure about the roll axis (kg m2).
    pub inertia_kg_m2: f64,
    /// S_G: static moment of the structure about the axis (kg m); negative = centre of gravity below it.
    pub static_moment_kg_m: f64,
    /// m: sliding mass (kg).
    pub slider_mass_kg: f64,
    /// K: dry friction moment (N m).
    pub friction_moment_n_m: f64,
    /// B: linear damping (N m s).
    pub linear_damping_n_m_s: f64,
    /// g (m/s2).
    pub gravity_m_s2: f64,
    /// eps of the smooth sign tanh(phi'/eps) in the friction term (rad/s).
    pub sign_smoothing_rad_s: f64,
}

impl RollParams {
    /// SPHERIC Test 9 values (docs/method.md "The rig"), benchmark-sheet gravity 9.81 m/s2, eps = 1e-3 rad/s.
    pub fn tc9() -> Self {
        RollParams {
            inertia_kg_m2: 26.9,
            static_moment_kg_m: -29.2,
            slider_mass_kg: 4.978,
            friction_moment_n_m: 0.540,
            linear_damping_n_m_s: 0.326,
            gravity_m_s2: 9.81,
            sign_smoothing_rad_s: 1e-3,
        }
    }
}

/// Roll angle (rad) and rate (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RollState {
    pub phi: f64,
    pub phi_dot: f64,
}

/// Moments about the roll axis (N m) and the resulting roll acceleration (rad/s2).
///
/// Definition (the equation of docs/method.md "The rig" rearranged):
///
/// ```text
/// (I0 + m xi^2) phi'' = q_structure + q_excitation + q_damp + q_fluid
/// q_structure  =  g S_G sin(phi)                   restoring gravity moment of the structure (S_G < 0)
/// q_excitation = -m xi (g cos(phi) + 2 xi' phi')   moment of the slider's weight and of its Coriolis term
/// q_damp       = -K tanh(phi'/eps) - B phi'        dry friction (smooth sign) and linear damping
/// q_fluid      =  moment of the fluid's forces on the tank walls (input)
/// ```
///
/// The slider's added inertia `m xi^2` stays on the left-hand side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RollMoments {
    pub phi_ddot: f64,
    pub q_excitation: f64,
    pub q_damp: f64,
    pub q_structure: f64,
    pub q_fluid: f64,
}

/// Smooth sign `tanh(x / eps)`; avoids the stiff switch of the dry-friction term at phi' = 0.
pub fn smooth_sign(x: f64, eps: f64) -> f64 {
    (x / eps).tanh()
}

/// Evaluates the moments of [`RollMoments`] and `phi''` for a roll state, slider state and fluid moment.
pub fn moments(
    params: &RollParams,
    state: &RollState,
    slider: SliderState,
    q_fluid: f64,
) -> RollMoments {
    let p = params;
    let (phi, w) = (state.phi, state.phi_dot);
    let m = p.slider_mass_kg;
    let q_structure = p.gravity_m_s2 * p.static_moment_kg_m * phi.sin();
    let q_excitation = -m * slider.xi * (p.gravity_m_s2 * phi.cos() + 2.0 * slider.xi_dot * w);
    let q_damp = -p.friction_moment_n_m * smooth_sign(w, p.sign_smoothing_rad_s)
        - p.linear_damping_n_m_s * w;
    let inertia = p.inertia_kg_m2 + m * slider.xi * slider.xi;
    RollMoments {
        phi_ddot: (q_structure + q_excitation + q_damp + q_fluid) / inertia,
        q_excitation,
        q_damp,
        q_structure,
        q_fluid,
    }
}

/// A record's value, rate and acceleration at sample `i`, from a quadratic least-squares
/// (Savitzky-Golay) fit over +-half_width samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothed {
    pub i: usize,
    pub value: f64,
    pub rate: f64,
    pub accel: f64,
}

/// [`Smoothed`] values at the samples of a uniformly sampled record that have a full window; None when
/// the sampling is not uniform or the record is shorter than two windows.
pub fn savitzky_golay(t: &[f64], y: &[f64], half_width: usize) -> Option<Vec<Smoothed>> {
    let n = t.len().min(y.len());
    let m = half_width.max(1);
    if n < 2 * m + 2 {
        return None;
    }
    let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
    if dt.is_nan() || dt <= 0.0 || t.windows(2).any(|w| ((w[1] - w[0]) - dt).abs() > 1e-3 * dt) {
        return None;
    }
    // Sums over k = -m..m of k^2 and k^4 for the symmetric quadratic fit.
    let ks = (-(m as i64)..=m as i64).map(|k| k as f64);
    let (s2, s4) = ks.fold((0.0, 0.0), |(a, b), k| (a + k * k, b + k * k * k * k));
    let nw = (2 * m + 1) as f64;
    let det = nw * s4 - s2 * s2;
    let mut out = Vec::with_capacity(n - 2 * m);
    for i in m..n - m {
        let (mut sy, mut sky, mut skky) = (0.0, 0.0, 0.0);
        for (k, y) in (-(m as i64)..=m as i64).zip(&y[i - m..=i + m]) {
            let k = k as f64;
            sy += y;
            sky += k * y;
            skky += k * k * y;
        }
        out.push(Smoothed {
            i,
            value: (s4 * sy - s2 * skky) / det,
            rate: sky / s2 / dt,
            accel: 2.0 * (nw * skky - s2 * sy) / det / (dt * dt),
        });
    }
    Some(out)
}

/// The fluid moment a measured roll record implies: the roll equation solved for Q_fluid,
/// `Q_fluid = (I0 + m xi^2) phi'' - q_structure - q_excitation - q_damp`, with phi, phi' and phi'' from
/// [`savitzky_golay`] over +-`half_width` samples of a uniformly sampled record.
/// Returns (t, Q_fluid) at the samples that have a full window; None when the sampling is not uniform.
/// Applied to the empty tank's record it measures how well the structure model itself fits (Q ~ 0).
pub fn implied_fluid_moment(
    params: &RollParams,
    t: &[f64],
    phi: &[f64],
    xi: &[f64],
    xi_dot: &[f64],
    half_width: usize,
) -> Option<Vec<(f64, f64)>> {
    let n = t.len().min(phi.len()).min(xi.len()).min(xi_dot.len());
    let fits = savitzky_golay(&t[..n], &phi[..n], half_width)?;
    let out = fits
        .iter()
        .map(|f| {
            let i = f.i;
            let slider = SliderState {
                xi: xi[i],
                xi_dot: xi_dot[i],
            };
            let state = RollState {
                phi: f.value,
                phi_dot: f.rate,
            };
            let without_fluid = moments(params, &state, slider, 0.0);
            let inertia = params.inertia_kg_m2 + params.slider_mass_kg * xi[i] * xi[i];
            (t[i], inertia * (f.accel - without_fluid.phi_ddot))
        })
        .collect();
    Some(out)
}

/// One classical fourth-order Runge-Kutta step of `y' = f(t, y)` from `t` to `t + h`.
pub fn rk4_step<const N: usize>(
    f: impl Fn(f64, &[f64; N]) -> [f64; N],
    t: f64,
    y: &[f64; N],
    h: f64,
) -> [f64; N] {
    let axpy = |a: f64, k: &[f64; N]| -> [f64; N] { std::array::from_fn(|i| y[i] + a * k[i]) };
    let k1 = f(t, y);
    let k2 = f(t + 0.5 * h, &axpy(0.5 * h, &k1));
    let k3 = f(t + 0.5 * h, &axpy(0.5 * h, &k2));
    let k4 = f(t + h, &axpy(h, &k3));
    std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Time integrator of the roll equation; owns the roll state and the current time (s).
#[derive(Debug, Clone)]
pub struct RollIntegrator {
    params: RollParams,
    state: RollState,
    t: f64,
}

impl RollIntegrator {
    /// Starts from `state` at time `t_s` (use the saved state and time for a restart).
    pub fn new(params: RollParams, state: RollState, t_s: f64) -> Self {
        RollIntegrator {
            params,
            state,
            t: t_s,
        }
    }

    /// Advances from `t` to `t + dt` with `substeps` equal RK4 steps (0 is treated as 1). `q_fluid`
    /// (N m) is held constant over the interval (it comes from the fluid step); the slider state is
    /// evaluated at every RK stage time. Returns the moments at the end state and time.
    pub fn advance(
        &mut self,
        dt: f64,
        substeps: usize,
        q_fluid: f64,
        excitation: &Excitation,
    ) -> RollMoments {
        let n = substeps.max(1);
        let h = dt / n as f64;
        let params = self.params;
        let rhs = |t: f64, y: &[f64; 2]| -> [f64; 2] {
            let s = RollState {
                phi: y[0],
                phi_dot: y[1],
            };
            [
                y[1],
                moments(&params, &s, excitation.eval(t), q_fluid).phi_ddot,
            ]
        };
        let t0 = self.t;
        let mut y = [self.state.phi, self.state.phi_dot];
        for k in 0..n {
            y = rk4_step(rhs, t0 + k as f64 * h, &y, h);
        }
        self.t = t0 + dt;
        self.state = RollState {
            phi: y[0],
            phi_dot: y[1],
        };
        moments(&params, &self.state, excitation.eval(self.t), q_fluid)
    }

    pub fn state(&self) -> RollState {
        self.state
    }

    /// Current time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn params(&self) -> &RollParams {
        &self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn implied_fluid_moment_recovers_the_moment_that_drove_the_roll() {
        // Integrate the roll under the paper's sine slider and a known fluid moment, sample at 1 ms like
        // the measured record, and ask the inversion for the moment back.
        let p = RollParams::tc9();
        let exc = Excitation::Sine {
            amplitude_m: 0.1,
            omega_rad_s: 3.26,
            phase_rad: std::f64::consts::PI,
        };
        let q_true = |t: f64| 2.0 * (3.1 * t + 0.7).sin();
        let dt = 1e-3;
        let mut roll = RollIntegrator::new(p, RollState::default(), 0.0);
        let (mut t, mut phi, mut xi, mut xid) = (vec![0.0], vec![0.0], vec![0.0], vec![0.0]);
        let s0 = exc.eval(0.0);
        xi[0] = s0.xi;
        xid[0] = s0.xi_dot;
        for k in 1..=8000 {
            // The fluid moment is held over each step, as in a run: evaluate it mid-step.
            roll.advance(dt, 4, q_true((k as f64 - 0.5) * dt), &exc);
            let s = exc.eval(roll.time());
            t.push(roll.time());
            phi.push(roll.state().phi);
            xi.push(s.xi);
            xid.push(s.xi_dot);
        }
        let q = implied_fluid_moment(&p, &t, &phi, &xi, &xid, 25).unwrap();
        assert_eq!(q.len(), t.len() - 50);
        // The fundamental (what analyze compares) comes back within 1% and 1 deg; the samples within
        // 0.05 rad/s of a roll reversal carry the dry friction's steep smoothed switch and are left out
        // of the sample-wise check. The others are within 4% of the amplitude: the fit's relative bias on
        // phi'' is about (w h)^2 / 7 = 1e-3 for h = 25 ms, on an inertia term of some 30 N m.
        let (tq, qq): (Vec<f64>, Vec<f64>) = q.iter().copied().unzip();
        let fit = crate::base::harmonic::fit_fundamental(&tq, &qq, 3.1, 2.0, 8.0);
        let want = crate::base::harmonic::fit_fundamental(
            &tq,
            &tq.iter().map(|&x| q_true(x)).collect::<Vec<_>>(),
            3.1,
            2.0,
            8.0,
        );
        assert!(
            (fit.amplitude / want.amplitude - 1.0).abs() < 0.01,
            "{fit:?} vs {want:?}"
        );
        let dphase = (fit.phase_rad - want.phase_rad).to_degrees();
        assert!(dphase.abs() < 1.0, "phase off by {dphase} deg");
        let rates: Vec<f64> = phi.windows(3).map(|w| (w[2] - w[0]) / (2.0 * dt)).collect();
        let worst = q
            .iter()
            .zip(&rates[24..])
            .filter(|(_, r)| r.abs() > 0.05)
            .map(|((tt, qq), _)| (qq - q_true(*tt)).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.08,
            "worst error {worst} N m against an amplitude of 2 N m"
        );
        // A record sampled unevenly is refused.
        let mut bad = t.clone();
        bad[100] += 3e-4;
        assert!(implied_fluid_moment(&p, &bad, &phi, &xi, &xid, 25).is_none());
    }

    #[test]
    fn static_equilibrium_with_offset_slider() {
        // Slider held at xi0: equilibrium g S_G sin(phi) = m g xi0 cos(phi) -> tan(phi) = m xi0 / S_G.
        let p = RollParams::tc9();
        let xi0 = 0.1;
        let phi = (p.slider_mass_kg * xi0 / p.static_moment_kg_m).atan();
        let m = moments(
            &p,
            &RollState { phi, phi_dot: 0.0 },
            SliderState {
                xi: xi0,
                xi_dot: 0.0,
            },
            0.0,
        );
        assert!(m.phi_ddot.abs() < 1e-12, "phi_ddot = {}", m.phi_ddot);
        // Slider at +xi tilts the tank clockwise (negative phi) with S_G < 0.
        assert!(phi < 0.0);
    }

    #[test]
    fn small_oscillation_period() {
        // No slider, no damping: small-angle period 2 pi sqrt(I0 / (g |S_G|)).
        let p = RollParams {
            friction_moment_n_m: 0.0,
            linear_damping_n_m_s: 0.0,
            slider_mass_kg: 0.0,
            ..RollParams::tc9()
        };
        let w0 = (p.gravity_m_s2 * -p.static_moment_kg_m / p.inertia_kg_m2).sqrt();
        let ex = Excitation::Sine {
            amplitude_m: 0.0,
            omega_rad_s: 1.0,
            phase_rad: 0.0,
        };
        let phi0 = 1e-5;
        let mut r = RollIntegrator::new(
            p,
            RollState {
                phi: phi0,
                phi_dot: 0.0,
            },
            0.0,
        );
        let period = 2.0 * std::f64::consts::PI / w0;
        let steps = 2000;
        for _ in 0..steps {
            r.advance(period / steps as f64, 1, 0.0, &ex);
        }
        assert!(
            (r.state().phi - phi0).abs() < 1e-8 * phi0,
            "phi(T) = {}",
            r.state().phi
        );
        assert!((r.time() - period).abs() < 1e-12);
    }
}
