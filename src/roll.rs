//! Roll equation of the SPHERIC Test 9 tank (METHOD.md section 2), roll angle `phi` counter-clockwise
//! positive:
//!
//! ```text
//! (I0 + m xi^2) phi'' + 2 m xi xi' phi' - g S_G sin(phi) + m g xi cos(phi) = Q_damp + Q_fluid
//! Q_damp = -K sgn(phi') - B phi',   sgn(x) = tanh(x / eps)
//! ```
//!
//! integrated with classical RK4, the fluid moment held constant over a fluid time step.

use crate::excitation::{Excitation, SliderState};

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
    /// SPHERIC Test 9 values (METHOD.md section 2), benchmark-sheet gravity 9.81 m/s2, eps = 1e-3 rad/s.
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
/// Definition (the equation of METHOD.md section 2 rearranged):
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
