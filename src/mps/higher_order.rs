//! Khayyer & Gotoh's higher-order PPE operators (docs/method.md "Higher-order PPE operators"): the
//! Laplacian from the kernel's derivatives (HL: 2010 in 2D, 2012 in 3D), the source from the number
//! density's time derivative (HS, 2009) and the error-compensating source (ECS, 2011).
//!
//! Both read a pair's Zhang-Wan weight W and recover W' and W'' from it (s = W + 1 = re / (0.85 r +
//! 0.15 re) is a function of r alone), so the rows take no distance that the standard ones do not.
//! Each is normalised on the ideal lattice, as lambda0 normalises the standard Laplacian, so that it
//! is exact for the quadratic (HL) or linear (HS) fields there.

use crate::base::geometry::Vec3;
use crate::mps::operators::{kernel, lattice_sites};

const A: f64 = 0.85;
const B: f64 = 0.15;

/// -W'(r)/r of the Zhang-Wan kernel, from W: 0.85^2 s^3 / (re^2 (1 - 0.15 s)); 0 outside the support.
#[inline]
pub fn slope_over_r(w: f64, re: f64) -> f64 {
    if w <= 0.0 {
        return 0.0;
    }
    let s = w + 1.0;
    // 1 - 0.15 s is 0.85 r s / re: it vanishes only for coincident particles.
    A * A * s * s * s / (re * re * (1.0 - B * s).max(1e-9))
}

/// W''(r) of the Zhang-Wan kernel, from W: 2 0.85^2 s^3 / re^2; 0 outside the support.
#[inline]
pub fn curvature(w: f64, re: f64) -> f64 {
    if w <= 0.0 {
        return 0.0;
    }
    let s = w + 1.0;
    2.0 * A * A * s * s * s / (re * re)
}

/// The HL pair weight K = W'' + (D - 3) W'/r (Khayyer & Gotoh 2010 in 2D, 2012 in 3D), from W.
#[inline]
pub fn hl_weight(w: f64, re: f64, dim: usize) -> f64 {
    curvature(w, re) + (3.0 - dim as f64) * slope_over_r(w, re)
}

/// Lattice sums of the higher-order operators, an ideal square (2D) or cubic (3D) lattice of
/// spacing l0, the particle itself excluded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HigherOrderLattice {
    /// Radius, m.
    pub re: f64,
    /// sum_j K(r_ij): the full support's weight, for `ppe_surface = "filled"`.
    pub k0: f64,
    /// 2D / sum_j K r^2: HL's prefactor, 1/m^2.
    pub laplacian_factor: f64,
    /// D / sum_j (-W'/r) r^2: HS's prefactor, so that it gives div u of a linear u on the lattice.
    pub source_factor: f64,
    /// sum_j (-W'/r) r^2 / (D n0): HS's lattice sum against Khayyer & Gotoh's 1/n0 (1 in the
    /// continuum limit).
    pub source_ratio: f64,
}

impl HigherOrderLattice {
    pub fn new(dim: usize, l0: f64, re_over_l0: f64) -> HigherOrderLattice {
        let re = re_over_l0 * l0;
        let (mut n0, mut k0, mut kr2, mut qr2) = (0.0, 0.0, 0.0, 0.0);
        for s in lattice_sites(dim, l0, re_over_l0) {
            let r2 = s.norm_squared();
            let w = kernel(r2.sqrt(), re);
            n0 += w;
            k0 += hl_weight(w, re, dim);
            kr2 += hl_weight(w, re, dim) * r2;
            qr2 += slope_over_r(w, re) * r2;
        }
        let d = dim as f64;
        HigherOrderLattice {
            re,
            k0,
            laplacian_factor: 2.0 * d / kr2,
            source_factor: d / qr2,
            source_ratio: qr2 / (d * n0),
        }
    }
}

/// HS's divergence of u at particle i: D / sum_lattice(q r^2) times sum_j q_ij (u_j - u_i) . (r_j -
/// r_i), q = -W'/r, over the neighbours `js` with weights `ws` of the radius `re`. It is
/// -(1/n0) Dn_i/Dt with Dn_i/Dt = sum_j W'(r_ij) (r_ij . u_ij) / r_ij (Khayyer & Gotoh 2009), with
/// the lattice's sum in place of D n0.
pub fn hs_divergence(
    pos: &[Vec3],
    u: &[Vec3],
    i: usize,
    (js, ws): (&[u32], &[f64]),
    re: f64,
    factor: f64,
) -> f64 {
    let (pi, ui) = (pos[i], u[i]);
    let mut s = 0.0;
    for (&j, &w) in js.iter().zip(ws) {
        let j = j as usize;
        s += slope_over_r(w, re) * (u[j] - ui).dot(&(pos[j] - pi));
    }
    s * factor
}

/// The ECS right-hand side b of lap P = b (Khayyer & Gotoh 2011), from HS's divergence `div` and
/// the compression eps = (n - n0)/n0: rho/dt div (1 + |eps|) - |dt div| rho/dt^2 eps. The density
/// term's weight |dt div| is the particle's own relative compression in the step, in place of a
/// fixed gamma; both extra terms vanish where the density holds n0 and the flow is divergence-free.
pub fn ecs_source(rho: f64, dt: f64, div: f64, eps: f64) -> f64 {
    rho / dt * div * (1.0 + eps.abs()) - (dt * div).abs() * rho / (dt * dt) * eps
}

#[cfg(test)]
mod tests {
    use super::*;

    /// W' and W'' recovered from W agree with the kernel's derivatives by central differences
    /// (step 1e-6 re: truncation about 1e-10 relative; 1e-6 relative tolerance).
    #[test]
    fn derivatives_from_the_weight_match_finite_differences() {
        let re = 3.1 * 0.004;
        for x in [0.1, 0.25, 0.5, 0.8, 0.99] {
            let r = x * re;
            let h = 1e-6 * re;
            let (wm, w, wp) = (kernel(r - h, re), kernel(r, re), kernel(r + h, re));
            let d1 = (wp - wm) / (2.0 * h);
            let d2 = (wp - 2.0 * w + wm) / (h * h);
            let q = slope_over_r(w, re);
            assert!(
                (q + d1 / r).abs() < 1e-6 * q,
                "-W'/r at {x} re: {q} vs {}",
                -d1 / r
            );
            let c = curvature(w, re);
            assert!((c - d2).abs() < 1e-4 * c, "W'' at {x} re: {c} vs {d2}");
        }
        assert_eq!(hl_weight(0.0, re, 3), 0.0);
        assert_eq!(slope_over_r(kernel(re, re), re), 0.0);
    }

    /// HS's lattice sum tends to Khayyer & Gotoh's D n0 as the radius grows (the continuum limit of
    /// sum_j (-W' r) is D n0): within 10% at 4 l0 in 2D and 3D.
    #[test]
    fn hs_normalisation_tends_to_n0() {
        for dim in [2, 3] {
            let c = HigherOrderLattice::new(dim, 0.004, 4.0);
            assert!(
                (c.source_ratio - 1.0).abs() < 0.1,
                "D={dim}: ratio {}",
                c.source_ratio
            );
        }
    }
}
