//! The pressure gradient of docs/method.md ("Operators", "Corrected gradient"): the Koshizuka,
//! Zhang & Wan and corrected forms, the blend of the P_min repulsion beside the walls, the surface
//! branch of `corrected_interior` (P_min over the fluid), and the corrective matrix. The tests of
//! `crate::mps::operators` check them with the other operators.

use crate::base::geometry::Vec3;
use crate::config::case::GradientModel;

/// Pair term of the gradient model: P_ij / r^2 (r_j - r_i) W, with P_ij = P_j + P_i (Zhang & Wan) or
/// P_j - P_min,i (Koshizuka). Multiply the sum by D/n0.
#[inline]
pub fn gradient_pair(rij: &Vec3, r2: f64, p_sum: f64, w: f64) -> Vec3 {
    rij * (p_sum / r2 * w)
}

/// P_min,i = min(P_i, min_j P_j) over the neighbours `js`. Four running minima break the chain of
/// dependent comparisons; a minimum picks one of its inputs, so the result is that of one chain.
fn least_pressure(p: &[f64], p_i: f64, js: &[u32]) -> f64 {
    let mut m = [p_i; 4];
    let quads = js.chunks_exact(4);
    let rest = quads.remainder();
    for q in quads {
        for (mk, &j) in m.iter_mut().zip(q) {
            *mk = mk.min(p[j as usize]);
        }
    }
    for &j in rest {
        m[0] = m[0].min(p[j as usize]);
    }
    m[0].min(m[1]).min(m[2].min(m[3]))
}

/// <grad P>_i = D/n0 sum_j P_ij / r_ij^2 (r_j - r_i) W(r_ij) over i's pairs `js` with weights `ws`
/// (docs/method.md, "Pressure gradient"): P_ij = P_j - P_min,i with P_min,i the least pressure of
/// i and its neighbours (Koshizuka & Oka), or P_j + P_i (Zhang & Wan, always repulsive). The corrected
/// models multiply the sum by the corrective matrix C_i of [`correction_matrix`], with
/// P_ij = P_j - P_min,i or P_j - P_i (`CorrectedInterior` is resolved per particle by
/// [`GradientModel::at`] first; unresolved it takes P_min,i). `d_over_n0` is D/n0.
pub fn gradient(
    pos: &[Vec3],
    p: &[f64],
    i: usize,
    js: &[u32],
    ws: &[f64],
    model: GradientModel,
    d_over_n0: f64,
) -> Vec3 {
    let p_i = p[i];
    let pmin = || least_pressure(p, p_i, js);
    // The pressure each pair's term is measured from (subtracted), or added for Zhang & Wan.
    let (base, sign) = match model {
        GradientModel::Koshizuka
        | GradientModel::CorrectedPmin
        | GradientModel::CorrectedInterior => (pmin(), -1.0),
        GradientModel::ZhangWan => (p_i, 1.0),
        GradientModel::Corrected => (p_i, -1.0),
    };
    let corrected = !matches!(model, GradientModel::Koshizuka | GradientModel::ZhangWan);
    gradient_from(pos, p, i, js, ws, base * sign, corrected, d_over_n0)
}

/// The corrected gradient with P_ij = P_j - P_i + theta (P_i - P_min,i): the exact form plus the share
/// theta of the P_min repulsion (`numerics.wall_pmin_fraction`; theta = 1 is `CorrectedPmin`).
pub fn blended_gradient(
    pos: &[Vec3],
    p: &[f64],
    i: usize,
    js: &[u32],
    ws: &[f64],
    theta: f64,
    d_over_n0: f64,
) -> Vec3 {
    let p_i = p[i];
    let base = p_i - theta * (p_i - least_pressure(p, p_i, js));
    gradient_from(pos, p, i, js, ws, -base, true, d_over_n0)
}

/// The corrected gradient with P_ij = P_j - P_min,i, P_min,i the least pressure of i and of its
/// neighbours that are fluid (`is_fluid`): `corrected_interior` beside the free surface. A wall's
/// extrapolated pressure is clamped at 0 above the water, below the surface's Dirichlet value when
/// that is not zero (`half_spacing`), and would lower the repulsion's reference at the contact line
/// alone (docs/stability.md section 14). With `theta` < 1 only that share of the repulsion is kept,
/// P_j - P_i + theta (P_i - P_min,i) (`numerics.surface_pmin_fraction`).
#[allow(clippy::too_many_arguments)]
pub fn surface_gradient(
    pos: &[Vec3],
    p: &[f64],
    is_fluid: impl Fn(usize) -> bool,
    i: usize,
    js: &[u32],
    ws: &[f64],
    theta: f64,
    d_over_n0: f64,
) -> Vec3 {
    let pmin = js
        .iter()
        .map(|&j| j as usize)
        .filter(|&j| is_fluid(j))
        .fold(p[i], |m, j| m.min(p[j]));
    let base = if theta == 1.0 {
        pmin
    } else {
        p[i] - theta * (p[i] - pmin)
    };
    gradient_from(pos, p, i, js, ws, -base, true, d_over_n0)
}

/// The share of the surface branch's repulsion at a distance `d` (m) from the nearest surface
/// particle: 1 within `ramp` (m) of it, falling linearly to 0 at `re`; 1 out to re without a ramp.
pub fn surface_share(d: f64, re: f64, ramp: Option<f64>) -> f64 {
    match ramp {
        Some(a) => ((re - d) / (re - a)).clamp(0.0, 1.0),
        None => 1.0,
    }
}

/// D/n0 sum_j (P_j + offset) / r_ij^2 (r_j - r_i) W(r_ij), times C_i when `corrected`.
#[allow(clippy::too_many_arguments)]
fn gradient_from(
    pos: &[Vec3],
    p: &[f64],
    i: usize,
    js: &[u32],
    ws: &[f64],
    offset: f64,
    corrected: bool,
    d_over_n0: f64,
) -> Vec3 {
    let pi = pos[i];
    let mut grad = Vec3::zeros();
    for (&j, &w) in js.iter().zip(ws) {
        let j = j as usize;
        let rij = pos[j] - pi;
        grad += gradient_pair(&rij, rij.norm_squared(), p[j] + offset, w);
    }
    let grad = grad * d_over_n0;
    if !corrected {
        return grad;
    }
    match correction_matrix(pos, i, js, ws, d_over_n0) {
        Some(c) => c * grad,
        None => grad,
    }
}

/// Smallest eigenvalue of C_i^-1 (1 on the full lattice) below which the corrective matrix is not used:
/// a particle with a half-empty support (a splash, a thin jet) keeps the plain gradient.
pub const CORRECTION_MIN_EIGENVALUE: f64 = 0.2;

/// The corrective matrix of the gradient (Randles & Libersky 1996; in MPS, Khayyer & Gotoh 2011,
/// Duan et al. 2019): C_i = [ D/n0 sum_j (r_ij r_ij^T / r_ij^2) W(r_ij) ]^-1, the inverse of what the
/// gradient operator gives for a unit linear field, so C_i <grad> is exact for any linear field on any
/// arrangement of neighbours. In 2D (every z is 0) the z row and column are the identity. None when
/// the inverse's smallest eigenvalue is below [`CORRECTION_MIN_EIGENVALUE`].
pub fn correction_matrix(
    pos: &[Vec3],
    i: usize,
    js: &[u32],
    ws: &[f64],
    d_over_n0: f64,
) -> Option<nalgebra::Matrix3<f64>> {
    let pi = pos[i];
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    for (&j, &w) in js.iter().zip(ws) {
        let rij = pos[j as usize] - pi;
        m += rij * rij.transpose() * (w / rij.norm_squared());
    }
    m *= d_over_n0;
    if m[(2, 2)] == 0.0 {
        // 2D: no z in any pair.
        m[(2, 2)] = 1.0;
    }
    let eig = m.symmetric_eigenvalues();
    if eig.min() < CORRECTION_MIN_EIGENVALUE {
        return None;
    }
    m.try_inverse()
}

#[cfg(test)]
mod tests {
    use super::surface_share;

    /// The ramp of `numerics.surface_pmin_ramp`: whole within a, none from re on, linear between.
    #[test]
    fn surface_share_ramps_from_a_to_re() {
        let (re, a) = (3.1, 1.0);
        assert_eq!(surface_share(0.0, re, Some(a)), 1.0);
        assert_eq!(surface_share(a, re, Some(a)), 1.0);
        assert!((surface_share(2.05, re, Some(a)) - 0.5).abs() < 1e-12);
        assert_eq!(surface_share(re, re, Some(a)), 0.0);
        assert_eq!(surface_share(2.0, re, None), 1.0);
    }
}
