//! The front and back walls of a 2D run. A 2D run of the TC9 tank leaves out the two walls b = 62 mm
//! apart, whose laminar oscillatory shear damps and slows the sloshing. For a flow oscillating at omega
//! relative to the walls, the walls act on the breadth-mean velocity with the force per unit mass
//! -Z U (complex amplitudes), which at the single frequency omega is the time-domain force
//! -(Re Z u_rel + (Im Z / omega) u_rel'): a damping rate and an added-mass ratio. Two models give Z:
//!
//! - `"stokes_layer"`: the thin layers of Stokes' second problem, tau / rho = sqrt(nu omega / 2) (u + u'
//!   / omega) on each wall, so Re Z = Im Z = kappa = (2 / b) sqrt(nu omega / 2). It holds while the layer
//!   thickness delta = sqrt(2 nu / omega) is far below b (0.8 mm against 62 mm for water in the TC9 tank:
//!   a damping ratio of kappa / (2 omega) and a frequency lower by about as much, 0.63% each).
//! - `"channel"`: the exact fully developed flow oscillating between the two plates, for any delta / b:
//!   Z = i omega tanh(s) / (s - tanh(s)), s = k b / 2, k^2 = i omega / nu ([`channel_impedance`]).
//!
//! docs/method.md "Side walls in 2D".

use crate::base::geometry::Vec3;
use nalgebra::Complex;

/// The walls' force per unit mass -(rate u_rel + added_mass u_rel'), u_rel the velocity relative to the
/// walls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SideWallShear {
    /// Damping rate Re Z, 1/s.
    pub rate: f64,
    /// Added-mass ratio Im Z / omega.
    pub added_mass: f64,
    /// The frequency the model is evaluated at, rad/s.
    pub omega: f64,
}

impl SideWallShear {
    /// The thin Stokes layers: rate = kappa, added mass = kappa / omega.
    pub fn stokes_layers(breadth: f64, viscosity: f64, omega: f64) -> SideWallShear {
        let kappa = 2.0 / breadth * (viscosity * omega / 2.0).sqrt();
        SideWallShear {
            rate: kappa,
            added_mass: kappa / omega,
            omega,
        }
    }

    /// The exact oscillating channel: rate = Re Z, added mass = Im Z / omega.
    pub fn channel(breadth: f64, viscosity: f64, omega: f64) -> SideWallShear {
        let z = channel_impedance(breadth, viscosity, omega);
        SideWallShear {
            rate: z.re,
            added_mass: z.im / omega,
            omega,
        }
    }

    /// Velocity after one step of the other accelerations `acc` and the walls' shear, from `u0`, with the
    /// walls' velocity at the particle going from `w_old` to `w_new`. The shear is implicit in the
    /// end-of-step relative velocity, so any rate dt is stable, and a rigid motion (u = w) feels no shear.
    pub fn advance(&self, u0: Vec3, acc: Vec3, w_old: Vec3, w_new: Vec3, dt: f64) -> Vec3 {
        let (kdt, kw) = (self.rate * dt, self.added_mass);
        (u0 + acc * dt + w_new * kdt + (u0 + w_new - w_old) * kw) / (1.0 + kdt + kw)
    }
}

/// Z of the flow oscillating at omega between two plates `breadth` apart, driven by a uniform force G
/// e^{i omega t} per unit mass: G = i omega U + Z U for the breadth-mean velocity U, so
/// Z = i omega tanh(s) / (s - tanh(s)), s = k b / 2 = (b / (2 delta)) (1 + i), delta = sqrt(2 nu / omega).
pub fn channel_impedance(breadth: f64, viscosity: f64, omega: f64) -> Complex<f64> {
    let a = 0.5 * breadth / (2.0 * viscosity / omega).sqrt();
    let s = Complex::new(a, a);
    let (t, s_minus_t) = if s.norm() < SERIES_BELOW {
        let d = s_minus_tanh_series(s);
        (s - d, d)
    } else {
        let t = tanh_right_half_plane(s);
        (t, s - t)
    };
    Complex::i() * omega * t / s_minus_t
}

/// Below this |s|, s - tanh(s) comes from its series, which the difference would lose to cancellation.
const SERIES_BELOW: f64 = 0.1;

/// tanh(s) for Re s > 0 as (1 - e^{-2s}) / (1 + e^{-2s}), which neither overflows nor loses digits for
/// large |s|.
fn tanh_right_half_plane(s: Complex<f64>) -> Complex<f64> {
    let e = (-2.0 * s).exp();
    (1.0 - e) / (1.0 + e)
}

/// s - tanh(s) = s^3/3 - 2 s^5/15 + 17 s^7/315 - 62 s^9/2835 + 1382 s^11/155925 - 21844 s^13/6081075
/// (truncation below 1e-14 relative for |s| < 0.1).
fn s_minus_tanh_series(s: Complex<f64>) -> Complex<f64> {
    const C: [f64; 6] = [
        1.0 / 3.0,
        -2.0 / 15.0,
        17.0 / 315.0,
        -62.0 / 2835.0,
        1382.0 / 155925.0,
        -21844.0 / 6081075.0,
    ];
    let z = s * s;
    let mut p = Complex::new(0.0, 0.0);
    for c in C.iter().rev() {
        p = p * z + *c;
    }
    p * z * s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// The TC9 breadth and the first sloshing mode.
    const B: f64 = 0.062;
    const OMEGA: f64 = 3.26;

    fn rel(a: Complex<f64>, b: Complex<f64>) -> f64 {
        (a - b).norm() / b.norm()
    }

    #[test]
    fn channel_impedance_has_the_thin_layer_and_poiseuille_limits() {
        // Thin layers: Z -> kappa (1 + i), off by about 1 / |s| = sqrt(2) delta / b.
        for nu in [1e-6, 1e-9, 1e-12, 1e-16] {
            let z = channel_impedance(B, nu, OMEGA);
            let kappa = SideWallShear::stokes_layers(B, nu, OMEGA).rate;
            let s_abs = B / (2.0 * nu / OMEGA).sqrt() / 2.0_f64.sqrt();
            let e = rel(z, Complex::new(kappa, kappa));
            println!("nu {nu:.0e}: |s| {s_abs:.3e}, Z off kappa (1 + i) by {e:.3e}");
            assert!(z.re.is_finite() && z.im.is_finite());
            assert!(
                e < 1.1 / s_abs && e > 0.9 / s_abs,
                "thin-layer limit off by {e}"
            );
        }
        // Thick layers: Re Z -> 12 nu / b^2 (plane Poiseuille), Im Z -> omega / 5, off by O(|s|^4) (the
        // first through the closed form, |s| = 0.18, the others through the series).
        for nu in [0.1, 1.0, 1e3] {
            let z = channel_impedance(B, nu, OMEGA);
            let s_abs = B / (2.0 * nu / OMEGA).sqrt() / 2.0_f64.sqrt();
            let (er, ei) = (
                z.re / (12.0 * nu / (B * B)) - 1.0,
                z.im / (OMEGA / 5.0) - 1.0,
            );
            println!("nu {nu:.0e}: |s| {s_abs:.3e}, Re Z / (12 nu / b^2) - 1 = {er:.2e}, Im Z / (omega / 5) - 1 = {ei:.2e}");
            // Re Z is 15 / |s|^2 times Im Z, so the complex division leaves Im Z some 1e-10 of round-off.
            let bound = s_abs.powi(4) + 1e-9;
            assert!(er.abs() < bound && ei.abs() < bound);
        }
        // The series and the closed form agree where one takes over from the other.
        for arg in [0.0, 0.25 * std::f64::consts::PI, 1.0] {
            let s = Complex::from_polar(SERIES_BELOW, arg);
            let d = s_minus_tanh_series(s);
            let e = rel(s - tanh_right_half_plane(s), d);
            assert!(
                e < 1e-11,
                "series and closed form differ by {e} at arg {arg}"
            );
        }
    }

    /// Breadth-mean velocity of water driven along a channel by G cos(omega t) between two walls b apart,
    /// with the breadth resolved by finite differences, and the same through each 2D model, after
    /// `periods` periods. Returns the fundamentals as complex amplitudes U (u = Re(U e^{i omega t})):
    /// the resolved one, then one per model.
    fn channel(
        b: f64,
        nu: f64,
        omega: f64,
        periods: f64,
        models: &[SideWallShear],
    ) -> (Complex<f64>, Vec<Complex<f64>>) {
        let g0 = 1.0;
        // Half the breadth, symmetric about the middle; the wall at y = 0.
        let delta = (2.0 * nu / omega).sqrt();
        let dy = (delta / 25.0).min(b / 200.0);
        let n = (0.5 * b / dy).round() as usize;
        let dy = 0.5 * b / n as f64;
        let dt = 0.4 * dy * dy / nu;
        let mut u = vec![0.0; n + 1];
        let mut next = u.clone();
        let mut um = vec![Vec3::zeros(); models.len()];
        let steps = (periods * TAU / omega / dt).round() as usize;
        let last = (TAU / omega / dt).round() as usize;
        let mut fd = (0.0, 0.0);
        let mut md = vec![(0.0, 0.0); models.len()];
        for s in 0..steps {
            let t = s as f64 * dt;
            let g = g0 * (omega * t).cos();
            for k in 1..=n {
                let up = if k == n { u[n - 1] } else { u[k + 1] };
                next[k] = u[k] + dt * (g + nu * (up - 2.0 * u[k] + u[k - 1]) / (dy * dy));
            }
            std::mem::swap(&mut u, &mut next);
            for (m, v) in models.iter().zip(um.iter_mut()) {
                *v = m.advance(*v, Vec3::new(g, 0.0, 0.0), Vec3::zeros(), Vec3::zeros(), dt);
            }
            if s + last >= steps {
                // Trapezoidal mean over the half breadth, then the fundamental over the last period.
                let mean = (u[1..n].iter().sum::<f64>() + 0.5 * u[n]) / n as f64;
                let tn = t + dt;
                let (c, sn) = ((omega * tn).cos(), (omega * tn).sin());
                fd = (fd.0 + mean * c, fd.1 + mean * sn);
                for (acc, v) in md.iter_mut().zip(&um) {
                    *acc = (acc.0 + v.x * c, acc.1 + v.x * sn);
                }
            }
        }
        // a cos + b sin = Re((a - i b) e^{i omega t}).
        let f = 2.0 / last as f64;
        let amp = |a: (f64, f64)| Complex::new(a.0 * f, -a.1 * f);
        (amp(fd), md.into_iter().map(amp).collect())
    }

    #[test]
    fn two_d_model_matches_the_resolved_channel() {
        // Water, an oil and glycerin at the TC9 first mode.
        for nu in [1.0e-6, 5.0e-5, 7.4e-4] {
            let thin = SideWallShear::stokes_layers(B, nu, OMEGA);
            let exact = SideWallShear::channel(B, nu, OMEGA);
            let (fd, md) = channel(B, nu, OMEGA, 12.0, &[thin, exact]);
            // Without walls U = G / (i omega); the periodic channel flow, U = G / (i omega) (1 - tanh(s) / s).
            // The closed form checks the grid; it lacks the time steps' phase shift of omega dt / 2 (0.036
            // deg) that the resolved flow and the models share.
            let free = Complex::new(0.0, -1.0 / OMEGA);
            let z = channel_impedance(B, nu, OMEGA);
            let theory = 1.0 / (Complex::i() * OMEGA + z);
            let delta = (2.0 * nu / OMEGA).sqrt();
            // Amplitude error in %, phase error in degrees, of a against the resolved channel.
            let err = |a: Complex<f64>| {
                let r = a / fd;
                (100.0 * (r.norm() - 1.0), r.arg().to_degrees())
            };
            // What the walls do to the resolved flow.
            let r = fd / free;
            let (eff_a, eff_p) = (100.0 * (1.0 - r.norm()), r.arg().to_degrees());
            println!(
                "nu {nu:.1e} m2/s, delta {:.1} mm: the walls take {eff_a:.2}% of the amplitude and shift the phase by {eff_p:+.2} deg",
                1e3 * delta
            );
            println!(
                "  Z: stokes_layer rate {:.4} 1/s, added mass {:.4}; channel rate {:.4} 1/s, added mass {:.4}",
                thin.rate, thin.added_mass, exact.rate, exact.added_mass
            );
            for (name, a) in [
                ("stokes_layer", md[0]),
                ("channel", md[1]),
                ("closed form", theory),
            ] {
                let (ea, ep) = err(a);
                println!(
                    "  {name:<12} off the resolved channel: amplitude {ea:+.3}%, phase {ep:+.3} deg, wall effect {:.2}%",
                    100.0 * rel(a - free, fd - free)
                );
            }
            let (ea, ep) = err(md[1]);
            let wall_effect = rel(md[1] - free, fd - free);
            assert!(
                ea.abs() < 0.1 && ep.abs() < 0.1,
                "channel model off by {ea}%, {ep} deg at nu {nu}"
            );
            assert!(
                wall_effect < 0.02,
                "channel model's wall effect off by {wall_effect} at nu {nu}"
            );
            if nu == 1.0e-6 {
                // Water loses about 1.3% of its mean velocity amplitude to the walls, and the thin layers
                // get that change within 5%.
                let thin_effect = rel(md[0] - free, fd - free);
                assert!(eff_a > 0.5 && eff_a < 3.0);
                assert!(
                    thin_effect < 0.05,
                    "thin layers off the resolved channel by {thin_effect}"
                );
            }
        }
    }

    #[test]
    fn rigid_motion_feels_no_shear() {
        let dt = 2e-4;
        let (w0, a) = (Vec3::new(0.1, -0.2, 0.0), Vec3::new(0.3, -9.81, 0.0));
        let w1 = w0 + a * dt;
        for m in [
            SideWallShear::stokes_layers(B, 1e-6, OMEGA),
            SideWallShear::channel(B, 7.4e-4, OMEGA),
        ] {
            let u = m.advance(w0, a, w0, w1, dt);
            assert!((u - w1).norm() < 1e-15);
        }
    }
}
