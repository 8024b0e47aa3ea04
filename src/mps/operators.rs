//! The MPS kernel, the lattice constants n0, lambda0 and |F0|, and the particle operators of docs/method.md
//! section 3 (Laplacian, divergence; the gradient's forms are in `crate::mps::gradient`) that the step
//! evaluates: the tests below check these very functions, the gradient's included.

use crate::base::geometry::Vec3;

/// Zhang-Wan kernel W(r) = re / (0.85 r + 0.15 re) - 1 for r <= re, else 0. No singularity at r = 0.
#[inline]
pub fn kernel(r: f64, re: f64) -> f64 {
    if r < re {
        re / (0.85 * r + 0.15 * re) - 1.0
    } else {
        0.0
    }
}

/// Relative margin over re^2 beyond which [`kernel_of_r2`] returns 0 without the square root: far above
/// the round-off of r^2 and re^2, so sqrt(r^2) >= re there for sure.
const BEYOND_RE2: f64 = 1.0 + 1e-12;

/// `kernel(r2.sqrt(), re)`, to the bit: 0 without the square root where r2 is clearly beyond re^2.
#[inline]
pub fn kernel_of_r2(r2: f64, re: f64) -> f64 {
    if r2 > re * re * BEYOND_RE2 {
        0.0
    } else {
        kernel(r2.sqrt(), re)
    }
}

/// True when r2 is clearly beyond r^2 (then sqrt(r2) >= r for sure), so a test `sqrt(r2) >= r` may skip
/// the square root.
#[inline]
pub fn clearly_beyond(r2: f64, r: f64) -> bool {
    r2 > r * r * BEYOND_RE2
}

/// The candidates of one particle that are not clearly beyond a radius, in their order, with r_ij^2
/// and W(r_ij): scratch space reused from particle to particle. The distances are taken in one pass
/// without a branch and the kernel in a second over contiguous r^2, which the compiler vectorises (the
/// square root and the division are the cost of a pair); W is [`kernel_of_r2`] to the bit. |r_ij| is
/// kept, so W/r takes no second square root. The vector r_ij is not kept: its consumers take it again
/// from positions the first pass brought into cache, cheaper than storing it.
#[derive(Debug, Default, Clone)]
pub struct NearPairs {
    len: usize,
    j: Vec<u32>,
    r2: Vec<f64>,
    r: Vec<f64>,
    w: Vec<f64>,
    quotient: Vec<f64>,
}

impl NearPairs {
    /// The candidates `js` of the particle at `pi` within `re` and a round-off sliver beyond it (there
    /// W = 0), with their weights W(r, re).
    pub fn gather(&mut self, pos: &[Vec3], pi: &Vec3, js: &[u32], re: f64) {
        self.gather_with(pos, pi, js, re, |r| kernel(r, re));
    }

    /// [`NearPairs::gather`] with the weight `weight(r)`, 0 from `support` on.
    pub fn gather_with(
        &mut self,
        pos: &[Vec3],
        pi: &Vec3,
        js: &[u32],
        support: f64,
        weight: impl Fn(f64) -> f64,
    ) {
        let n = js.len();
        if self.j.len() < n {
            self.j.resize(n, 0);
            self.r2.resize(n, 0.0);
            self.r.resize(n, 0.0);
            self.w.resize(n, 0.0);
            self.quotient.resize(n, 0.0);
        }
        // Every candidate is written and the kept ones advance the cursor: no branch to mispredict.
        let (jv, r2v) = (&mut self.j[..n], &mut self.r2[..n]);
        let mut m = 0;
        for &j in js {
            let r2 = (pos[j as usize] - pi).norm_squared();
            jv[m] = j;
            r2v[m] = r2;
            m += usize::from(!clearly_beyond(r2, support));
        }
        self.len = m;
        // r is kept: W/r then needs no second square root.
        let wr = self.w[..m].iter_mut().zip(&mut self.r[..m]);
        for ((w, r), &r2) in wr.zip(&self.r2[..m]) {
            *r = r2.sqrt();
            *w = weight(*r);
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The neighbours.
    pub fn j(&self) -> &[u32] {
        &self.j[..self.len]
    }

    /// |r_j - r_i|^2.
    pub fn r2(&self) -> &[f64] {
        &self.r2[..self.len]
    }

    /// The weights.
    pub fn w(&self) -> &[f64] {
        &self.w[..self.len]
    }

    /// [`NearPairs::quotient`] := W / r per pair (`w / rij.norm()` to the bit), in one vectorised pass.
    pub fn set_w_over_r(&mut self) {
        let m = self.len;
        let q = self.quotient[..m].iter_mut().zip(&self.w[..m]);
        for ((q, &w), &r) in q.zip(&self.r[..m]) {
            *q = w / r;
        }
    }

    /// [`NearPairs::quotient`] := W / r^2 per pair, in one vectorised pass.
    pub fn set_w_over_r2(&mut self) {
        let m = self.len;
        let q = self.quotient[..m].iter_mut().zip(&self.w[..m]);
        for ((q, &w), &r2) in q.zip(&self.r2[..m]) {
            *q = w / r2;
        }
    }

    /// The quotients of the last [`NearPairs::set_w_over_r`] or [`NearPairs::set_w_over_r2`].
    pub fn quotient(&self) -> &[f64] {
        &self.quotient[..self.len]
    }
}

/// The sites of the ideal square (2D) or cubic (3D) lattice of spacing l0 around the origin, the origin
/// excluded, out to at least `re_over_l0` + 1 spacings along each axis: every site within re and some
/// beyond (their W is 0).
pub fn lattice_sites(dim: usize, l0: f64, re_over_l0: f64) -> impl Iterator<Item = Vec3> {
    let k = re_over_l0.ceil() as i32 + 1;
    let kz = if dim == 3 { k } else { 0 };
    (-k..=k)
        .flat_map(move |i| (-k..=k).flat_map(move |j| (-kz..=kz).map(move |m| (i, j, m))))
        .filter(|&s| s != (0, 0, 0))
        .map(move |(i, j, m)| Vec3::new(i as f64, j as f64, m as f64) * l0)
}

/// Constants of a full, ideal square (2D) or cubic (3D) lattice of spacing l0, particle itself excluded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatticeConstants {
    /// Radius, m.
    pub re: f64,
    /// n0 = sum_j W(r_ij).
    pub n0: f64,
    /// lambda0 = sum_j W r^2 / sum_j W, m^2.
    pub lambda0: f64,
    /// |F| of a particle on a flat free surface (neighbours beside and below only), normalised by n0.
    pub f0: f64,
}

impl LatticeConstants {
    pub fn new(dim: usize, l0: f64, re_over_l0: f64) -> LatticeConstants {
        let re = re_over_l0 * l0;
        let (mut n0, mut wr2, mut fy) = (0.0, 0.0, 0.0);
        for s in lattice_sites(dim, l0, re_over_l0) {
            let r = s.norm();
            let w = kernel(r, re);
            n0 += w;
            wr2 += w * r * r;
            // Surface particle: neighbours beside (y = 0) and below (y < 0); F = sum (r_i - r_j)/r W.
            if s.y <= 0.0 {
                fy += -s.y / r * w;
            }
        }
        let d = dim as f64;
        LatticeConstants {
            re,
            n0,
            lambda0: wr2 / n0,
            f0: (d / n0 * fy).abs(),
        }
    }

    /// 2D / (n0 lambda0): the Laplacian's prefactor, 1/m^2.
    pub fn laplacian_factor(&self, dim: usize) -> f64 {
        2.0 * dim as f64 / (self.n0 * self.lambda0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The check values of docs/method.md (4 decimals printed, so 1e-4 relative tolerance).
    #[test]
    fn lattice_constants_match_method_table() {
        let table = [
            (2, 2.1, 4.9160, 1.4156, 0.5648),
            (2, 3.1, 13.5132, 2.6065, 0.5890),
            (2, 4.0, 24.5360, 4.0660, 0.6009),
            (3, 2.1, 11.0793, 1.7374, 0.6324),
            (3, 3.1, 40.3232, 3.4072, 0.6796),
            (3, 4.0, 90.6078, 5.5627, 0.7019),
        ];
        let l0 = 0.004;
        for (d, re, n0, lam, f0) in table {
            let c = LatticeConstants::new(d, l0, re);
            assert!(
                (c.n0 - n0).abs() < 1e-4 * n0,
                "D={d} re={re}: n0 {} vs {n0}",
                c.n0
            );
            let lam_l0 = c.lambda0 / (l0 * l0);
            assert!(
                (lam_l0 - lam).abs() < 1e-4 * lam,
                "D={d} re={re}: lambda0 {lam_l0} vs {lam}"
            );
            assert!(
                (c.f0 - f0).abs() < 1e-4,
                "D={d} re={re}: F0 {} vs {f0}",
                c.f0
            );
        }
    }

    #[test]
    fn kernel_values() {
        let re = 2.1;
        assert!((kernel(0.0, re) - (1.0 / 0.15 - 1.0)).abs() < 1e-12);
        assert!((kernel(1.0, re) - (2.1 / (0.85 + 0.315) - 1.0)).abs() < 1e-12);
        assert!(kernel(re, re).abs() < 1e-12);
        assert_eq!(kernel(2.2, re), 0.0);
    }
}

/// Pair term of the divergence model: (u_j - u_i) . (r_j - r_i) / r^2 W. Multiply the sum by D/n0.
#[inline]
pub fn divergence_pair(uij: &Vec3, rij: &Vec3, r2: f64, w: f64) -> f64 {
    uij.dot(rij) / r2 * w
}

/// sum_j (u_j - u_i) W(r_ij) over the neighbours `nbrs` of i within `re`: the Laplacian
/// <lap u>_i = 2D/(n0 lambda0) times this sum (Koshizuka & Oka; docs/method.md, "Laplacian"), the
/// viscous term of the step. `pairs` is scratch space.
pub fn laplacian_sum(
    pos: &[Vec3],
    u: &[Vec3],
    i: usize,
    nbrs: &[u32],
    re: f64,
    pairs: &mut NearPairs,
) -> Vec3 {
    laplacian_sum_weighted(pos, u, i, nbrs, re, pairs, |_| 1.0)
}

/// sum_j (u_j - u_i) W(r_ij) c_j with a per-pair factor `c(j)` (a pair viscosity, for one): the shared
/// loop of [`laplacian_sum`] (c = 1, the same bits) and the SPS viscous term.
pub fn laplacian_sum_weighted(
    pos: &[Vec3],
    u: &[Vec3],
    i: usize,
    nbrs: &[u32],
    re: f64,
    pairs: &mut NearPairs,
    c: impl Fn(usize) -> f64,
) -> Vec3 {
    pairs.gather(pos, &pos[i], nbrs, re);
    laplacian_sum_listed(u, i, pairs.j(), pairs.w(), c)
}

/// [`laplacian_sum_weighted`] over pairs already found: i's neighbours `js` with their weights `ws`
/// (the pairs with W = 0 add nothing).
pub fn laplacian_sum_listed(
    u: &[Vec3],
    i: usize,
    js: &[u32],
    ws: &[f64],
    c: impl Fn(usize) -> f64,
) -> Vec3 {
    let ui = u[i];
    let mut s = Vec3::zeros();
    for (&j, &w) in js.iter().zip(ws) {
        if w > 0.0 {
            let j = j as usize;
            s += (u[j] - ui) * (w * c(j));
        }
    }
    s
}

/// <div u>_i = D/n0 sum_j (u_j - u_i) . (r_j - r_i) / r_ij^2 W(r_ij) over i's pairs `js` with weights
/// `ws` (docs/method.md, "Divergence"). `d_over_n0` is D/n0.
pub fn divergence(
    pos: &[Vec3],
    u: &[Vec3],
    i: usize,
    js: &[u32],
    ws: &[f64],
    d_over_n0: f64,
) -> f64 {
    let (pi, ui) = (pos[i], u[i]);
    let mut s = 0.0;
    for (&j, &w) in js.iter().zip(ws) {
        let j = j as usize;
        let rij = pos[j] - pi;
        s += divergence_pair(&(u[j] - ui), &rij, rij.norm_squared(), w);
    }
    s * d_over_n0
}

#[cfg(test)]
mod operator_tests {
    use super::*;
    use crate::config::case::GradientModel;
    use crate::mps::gradient::*;
    use crate::mps::neighbors::{NeighborList, WeightedList};
    use crate::mps::surface::density_and_asymmetry;

    /// A lattice of spacing l0 around the origin, big enough that the centre particle has full support.
    fn lattice(dim: usize, l0: f64, half: i32) -> (Vec<Vec3>, usize) {
        let mut pos = Vec::new();
        let kz = if dim == 3 { half } else { 0 };
        let mut centre = 0;
        for k in -kz..=kz {
            for j in -half..=half {
                for i in -half..=half {
                    if i == 0 && j == 0 && k == 0 {
                        centre = pos.len();
                    }
                    pos.push(Vec3::new(i as f64 * l0, j as f64 * l0, k as f64 * l0));
                }
            }
        }
        (pos, centre)
    }

    /// The lists the step builds for particle i: all neighbours within `re`, and the weighted pairs.
    fn lists(pos: &[Vec3], i: usize, re: f64, dim: usize) -> (NeighborList, WeightedList) {
        let mut nl = NeighborList::default();
        nl.build(pos, |_| true, |k| k == i, re, dim);
        let mut near = WeightedList::default();
        near.filter(&nl, pos, re, |r| kernel(r, re));
        (nl, near)
    }

    /// On an interior particle of the ideal lattice the models are exact for these fields (by lattice
    /// symmetry and because n0 and lambda0 come from the same lattice), so the tolerance is round-off: 1e-9
    /// relative.
    #[test]
    fn operators_exact_on_interior_lattice() {
        let l0 = 0.004;
        for dim in [2, 3] {
            for re in [2.1, 3.1, 4.0] {
                let c = LatticeConstants::new(dim, l0, re);
                let (pos, i) = lattice(dim, l0, 6);
                let (nl, near) = lists(&pos, i, c.re, dim);
                let (js, ws) = near.of(i);
                let d_over_n0 = dim as f64 / c.n0;
                let mut pairs = NearPairs::default();
                pairs.gather(&pos, &pos[i], nl.of(i), c.re);
                let (n, f) = density_and_asymmetry(&pos, i, &mut pairs, d_over_n0);
                assert!((n - c.n0).abs() < 1e-9 * c.n0, "n0 D={dim} re={re}");
                assert!(
                    f.norm() < 1e-9,
                    "F of an interior particle D={dim} re={re}: {f:?}"
                );
                // Gradient of the linear field P = a . r + 7, in both models.
                let a = Vec3::new(3.0, -2.0, if dim == 3 { 1.5 } else { 0.0 });
                let p: Vec<f64> = pos.iter().map(|r| a.dot(r) + 7.0).collect();
                for model in [
                    GradientModel::Koshizuka,
                    GradientModel::ZhangWan,
                    GradientModel::CorrectedPmin,
                    GradientModel::Corrected,
                ] {
                    let g = gradient(&pos, &p, i, js, ws, model, d_over_n0);
                    assert!(
                        (g - a).norm() < 1e-9 * a.norm(),
                        "grad {model:?} D={dim} re={re}: {g:?}"
                    );
                }
                // Laplacian of u = (x^2, 2 y^2, 3 z^2): exact (2, 4, 6) (no z in 2D).
                let u: Vec<Vec3> = pos
                    .iter()
                    .map(|r| Vec3::new(r.x * r.x, 2.0 * r.y * r.y, 3.0 * r.z * r.z))
                    .collect();
                let want = Vec3::new(2.0, 4.0, if dim == 3 { 6.0 } else { 0.0 });
                let l = laplacian_sum(&pos, &u, i, nl.of(i), c.re, &mut NearPairs::default())
                    * c.laplacian_factor(dim);
                assert!(
                    (l - want).norm() < 1e-9 * want.norm(),
                    "lap D={dim} re={re}: {l:?}"
                );
                // Divergence of u = (x, 2y, 3z): exact 3 (2D) or 6 (3D).
                let u: Vec<Vec3> = pos
                    .iter()
                    .map(|r| Vec3::new(r.x, 2.0 * r.y, 3.0 * r.z))
                    .collect();
                let want = if dim == 3 { 6.0 } else { 3.0 };
                let dv = divergence(&pos, &u, i, js, ws, d_over_n0);
                assert!((dv - want).abs() < 1e-9 * want, "div D={dim} re={re}: {dv}");
            }
        }
    }

    /// The gathered pairs are the candidates not clearly beyond the radius, in their order, with the
    /// weights of `kernel_of_r2` and the quotients W/r and W/r^2, to the bit.
    #[test]
    fn near_pairs_match_the_kernel_bit_for_bit() {
        let l0 = 0.004;
        let c = LatticeConstants::new(3, l0, 3.1);
        let (mut pos, i) = lattice(3, l0, 4);
        for (k, p) in pos.iter_mut().enumerate() {
            p.x += ((k * 37 % 11) as f64 - 5.0) * 0.03 * l0;
        }
        let mut nl = NeighborList::default();
        nl.build(&pos, |_| true, |k| k == i, c.re + 0.2 * l0, 3);
        let mut pairs = NearPairs::default();
        pairs.gather(&pos, &pos[i], nl.of(i), c.re);
        let want: Vec<(u32, f64)> = nl
            .of(i)
            .iter()
            .map(|&j| (j, (pos[j as usize] - pos[i]).norm_squared()))
            .filter(|&(_, r2)| !clearly_beyond(r2, c.re))
            .collect();
        assert!(want.len() < nl.of(i).len());
        let got: Vec<(u32, f64)> = pairs
            .j()
            .iter()
            .copied()
            .zip(pairs.r2().iter().copied())
            .collect();
        assert_eq!(got, want);
        for (&w, &(_, r2)) in pairs.w().iter().zip(&want) {
            assert_eq!(w.to_bits(), kernel_of_r2(r2, c.re).to_bits());
        }
        pairs.set_w_over_r();
        for ((&q, &w), &(_, r2)) in pairs.quotient().iter().zip(pairs.w()).zip(&want) {
            assert_eq!(q.to_bits(), (w / r2.sqrt()).to_bits());
        }
        pairs.set_w_over_r2();
        for ((&q, &w), &(_, r2)) in pairs.quotient().iter().zip(pairs.w()).zip(&want) {
            assert_eq!(q.to_bits(), (w / r2).to_bits());
        }
    }

    /// The pressure gradient of the cases (the default model, Koshizuka, at the default radius 3.1 l0 in
    /// 2D) on an interior particle of a lattice under the linear hydrostatic field P = rho g (h - y): the
    /// model gives exactly (0, -rho g) because sum_j (r_j - r_i)(r_j - r_i)^T / r^2 W = n0/D I on the
    /// lattice and the P_min,i term cancels by symmetry; round-off only, 1e-9 relative.
    #[test]
    fn default_gradient_of_hydrostatic_field_is_exact() {
        let (l0, rho, g, h) = (0.008, 1000.0, 9.81, 0.1);
        let c = LatticeConstants::new(2, l0, 3.1);
        let (pos, i) = lattice(2, l0, 5);
        let (_, near) = lists(&pos, i, c.re, 2);
        let (js, ws) = near.of(i);
        let p: Vec<f64> = pos.iter().map(|r| rho * g * (h - r.y)).collect();
        let grad = gradient(&pos, &p, i, js, ws, GradientModel::Koshizuka, 2.0 / c.n0);
        let want = Vec3::new(0.0, -rho * g, 0.0);
        assert!(
            (grad - want).norm() < 1e-9 * rho * g,
            "{grad:?} vs {want:?}"
        );
    }

    /// On a disordered arrangement (every particle displaced by up to 0.2 l0, a deterministic
    /// pseudo-random pattern) the plain gradients of a linear field err at first order, and the corrected
    /// ones are exact to round-off: C_i inverts exactly what the operator gives for a linear field.
    /// Tolerance 1e-9 relative for the corrected; the plain must err by more than 1% for the test to mean
    /// anything.
    #[test]
    fn corrected_gradient_is_exact_on_a_disordered_arrangement() {
        for dim in [2, 3] {
            let l0 = 0.004;
            let c = LatticeConstants::new(dim, l0, 3.1);
            let (mut pos, i) = lattice(dim, l0, 5);
            let mut seed = 12345u64;
            let mut jitter = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 0.4 * l0
            };
            for r in pos.iter_mut() {
                r.x += jitter();
                r.y += jitter();
                if dim == 3 {
                    r.z += jitter();
                }
            }
            let (_, near) = lists(&pos, i, c.re, dim);
            let (js, ws) = near.of(i);
            let d_over_n0 = dim as f64 / c.n0;
            let a = Vec3::new(3.0, -2.0, if dim == 3 { 1.5 } else { 0.0 });
            let p: Vec<f64> = pos.iter().map(|r| a.dot(r) + 7.0).collect();
            let plain = gradient(&pos, &p, i, js, ws, GradientModel::Koshizuka, d_over_n0);
            assert!((plain - a).norm() > 1e-2 * a.norm(), "D={dim}: {plain:?}");
            for model in [GradientModel::Corrected, GradientModel::CorrectedPmin] {
                let g = gradient(&pos, &p, i, js, ws, model, d_over_n0);
                let err = if model == GradientModel::Corrected {
                    (g - a).norm()
                } else {
                    // P_min adds C_i times the constant's (nonzero) plain gradient: only the linear part is exact.
                    let pm = js.iter().map(|&j| p[j as usize]).fold(p[i], f64::min);
                    let c0: Vec<f64> = pos.iter().map(|_| p[i] - pm).collect();
                    let k =
                        gradient(&pos, &c0, i, js, ws, GradientModel::ZhangWan, d_over_n0) * 0.5;
                    let cm = correction_matrix(&pos, i, js, ws, d_over_n0).unwrap();
                    (g - a - cm * k).norm()
                };
                assert!(err < 1e-9 * a.norm(), "{model:?} D={dim}: {g:?}");
            }
            // The interior form is the exact one away from the surface and the P_min one near it.
            for (near_boundary, like) in [
                (false, GradientModel::Corrected),
                (true, GradientModel::CorrectedPmin),
            ] {
                let m = GradientModel::CorrectedInterior.at(near_boundary);
                let g = gradient(&pos, &p, i, js, ws, m, d_over_n0);
                let want = gradient(&pos, &p, i, js, ws, like, d_over_n0);
                assert_eq!(g, want, "D={dim}, near_boundary {near_boundary}");
            }
            // The blend with theta of the P_min repulsion is linear in theta between the exact form
            // (theta = 0) and the corrected P_min form (theta = 1), to round-off.
            let exact = gradient(&pos, &p, i, js, ws, GradientModel::Corrected, d_over_n0);
            let pmin = gradient(&pos, &p, i, js, ws, GradientModel::CorrectedPmin, d_over_n0);
            for theta in [0.0, 0.1, 0.5, 1.0] {
                let g = blended_gradient(&pos, &p, i, js, ws, theta, d_over_n0);
                let want = exact + (pmin - exact) * theta;
                assert!(
                    (g - want).norm() < 1e-9 * a.norm(),
                    "D={dim}, theta {theta}: {g:?} against {want:?}"
                );
            }
            // Beside the surface P_min is over the fluid: with every neighbour fluid it is the
            // P_min form; with the neighbours of odd id walls at P = 0 it is that form measured
            // from the fluid's least pressure, not from the walls' 0.
            let all = surface_gradient(&pos, &p, |_| true, i, js, ws, 1.0, d_over_n0);
            assert!((all - pmin).norm() < 1e-12 * a.norm(), "D={dim}: {all:?}");
            // With every neighbour fluid the surface branch's share theta is the blend's.
            for theta in [0.0, 0.3] {
                let g = surface_gradient(&pos, &p, |_| true, i, js, ws, theta, d_over_n0);
                let want = blended_gradient(&pos, &p, i, js, ws, theta, d_over_n0);
                assert!(
                    (g - want).norm() < 1e-12 * a.norm(),
                    "D={dim}, theta {theta}"
                );
            }
            let is_fluid = |j: usize| j.is_multiple_of(2) || j == i;
            let mut q = p.clone();
            for &j in js {
                if !is_fluid(j as usize) {
                    q[j as usize] = 0.0;
                }
            }
            let pm_f = js
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| is_fluid(j))
                .fold(q[i], |m, j| m.min(q[j]));
            let ones = vec![1.0; pos.len()];
            let s = gradient(&pos, &ones, i, js, ws, GradientModel::ZhangWan, d_over_n0) * 0.5;
            let cm = correction_matrix(&pos, i, js, ws, d_over_n0).unwrap();
            let walls_min = gradient(&pos, &q, i, js, ws, GradientModel::CorrectedPmin, d_over_n0);
            let want = walls_min - cm * s * pm_f;
            let g = surface_gradient(&pos, &q, is_fluid, i, js, ws, 1.0, d_over_n0);
            assert!(pm_f > 1.0, "D={dim}: the fluid's least pressure {pm_f}");
            assert!(
                (g - want).norm() < 1e-9 * want.norm(),
                "D={dim}: {g:?} against {want:?}"
            );
            assert!((g - walls_min).norm() > 1e-3 * want.norm(), "D={dim}");
        }
    }
}
