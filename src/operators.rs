//! The MPS kernel and the lattice constants n0, lambda0 and |F0| (METHOD.md section 3).

/// Zhang-Wan kernel W(r) = re / (0.85 r + 0.15 re) - 1 for r <= re, else 0. No singularity at r = 0.
#[inline]
pub fn kernel(r: f64, re: f64) -> f64 {
    if r < re {
        re / (0.85 * r + 0.15 * re) - 1.0
    } else {
        0.0
    }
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
        let k = re_over_l0.ceil() as i32 + 1;
        let (mut n0, mut wr2, mut fy) = (0.0, 0.0, 0.0);
        let kz = if dim == 3 { k } else { 0 };
        for i in -k..=k {
            for j in -k..=k {
                for m in -kz..=kz {
                    if i == 0 && j == 0 && m == 0 {
                        continue;
                    }
                    let (x, y, z) = (i as f64 * l0, j as f64 * l0, m as f64 * l0);
                    let r = (x * x + y * y + z * z).sqrt();
                    let w = kernel(r, re);
                    n0 += w;
                    wr2 += w * r * r;
                    // Surface particle: neighbours beside (j = 0) and below (j < 0); F = sum (r_i - r_j)/r W.
                    if j <= 0 {
                        fy += -y / r * w;
                    }
                }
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

    /// The check values of METHOD.md section 3 (4 decimals printed, so 1e-4 relative tolerance).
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
            assert!((c.n0 - n0).abs() < 1e-4 * n0, "D={d} re={re}: n0 {} vs {n0}", c.n0);
            let lam_l0 = c.lambda0 / (l0 * l0);
            assert!((lam_l0 - lam).abs() < 1e-4 * lam, "D={d} re={re}: lambda0 {lam_l0} vs {lam}");
            assert!((c.f0 - f0).abs() < 1e-4, "D={d} re={re}: F0 {} vs {f0}", c.f0);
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
