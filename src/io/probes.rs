//! Pressure probes and wave gauges (`[[probes]]` in the case file, `config::probes`), each a series
//! column `probe_<name>`.
//!
//! - `frame = "tank"` (default): the position is in tank (body) coordinates and moves with the tank;
//!   `frame = "fixed"`: world coordinates (the world frame is the tank frame at zero roll).
//! - Pressure (Pa): P(x) = sum_j W(|r_j - x|) (P_j + rho g (y_j - y_x)) / sum_j W over the fluid particles
//!   within the Laplacian radius of x (the same interpolation as the wall pressure of `q_fluid`), clamped at
//!   zero; 0 (air, gauge pressure) when no fluid particle is within the radius.
//! - Wave gauge (m): the fluid particles in a column of half-width l0 around the gauge (x, and z in 3D) are
//!   binned by height in bins of l0, along the tank's y axis for a tank-frame gauge and along world vertical
//!   for a fixed one. From the lowest occupied bin upwards the run of occupied bins continues across at most
//!   one empty bin; the elevation is the highest particle of that run plus l0/2, so droplets above a gap do
//!   not count. It is the height above the inner bottom (tank frame) or the world y (fixed frame, 0 at the
//!   inner bottom at zero roll); NaN when the column holds no fluid.
//!
//! Evaluation sums (pressure) and maxima (gauge bins) over the particles each rank owns, reduced over all
//! ranks, so slab boundaries need no ghosts.

use crate::base::geometry::{Pose, Vec3};
use crate::config::case::Case;
use crate::config::probes::{ProbeFrame, ProbeKind, ProbeSpec};
use crate::mps::operators::kernel;
use crate::parallel::domain::Domain;
use crate::particles::{Kind, Particles};

/// Height bins of one wave gauge.
#[derive(Debug, Clone, Copy)]
struct Bins {
    y0: f64,
    n: usize,
}

/// The probes of a case, ready to evaluate.
#[derive(Debug, Clone)]
pub struct Probes {
    specs: Vec<ProbeSpec>,
    points: Vec<Vec3>,
    bins: Vec<Option<Bins>>,
    dim: usize,
    l0: f64,
    /// Interpolation radius of the pressure probes, m.
    re: f64,
    /// rho g, Pa/m.
    rho_g: f64,
}

impl Probes {
    /// `re`: the pressure interpolation radius, m (the Laplacian radius).
    pub fn from_case(case: &Case, re: f64) -> Probes {
        let dim = case.dimension();
        let l0 = case.numerics.l0;
        let t = &case.tank;
        // The roll axis (mid-length, axis_height): the farthest corner bounds where fixed gauges look.
        let (cx, cy) = (0.5 * t.length, t.axis_height);
        let reach = (cx * cx + cy.abs().max((t.height - cy).abs()).powi(2)).sqrt();
        let bins = case
            .probes
            .iter()
            .map(|p| {
                (p.kind == ProbeKind::WaveGauge).then(|| {
                    let (lo, hi) = match p.frame {
                        ProbeFrame::Tank => (-l0, t.height + 4.0 * l0),
                        ProbeFrame::Fixed => (cy - reach - l0, cy + reach + l0),
                    };
                    Bins {
                        y0: lo,
                        n: ((hi - lo) / l0).ceil() as usize,
                    }
                })
            })
            .collect();
        Probes {
            points: case.probes.iter().map(|p| p.point(dim)).collect(),
            specs: case.probes.clone(),
            bins,
            dim,
            l0,
            re,
            rho_g: case.fluid.density * case.fluid.gravity,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// Series columns, in case order.
    pub fn columns(&self) -> Vec<String> {
        self.specs.iter().map(ProbeSpec::column).collect()
    }

    /// The values when there is no fluid at all (empty tank): 0 Pa and NaN m.
    pub fn dry(&self) -> Vec<f64> {
        self.specs
            .iter()
            .map(|s| match s.kind {
                ProbeKind::Pressure => 0.0,
                ProbeKind::WaveGauge => f64::NAN,
            })
            .collect()
    }

    /// Every probe's value at the current particle positions and pose; the same on every rank.
    /// Collective: every rank calls it at the same step.
    pub fn evaluate(&self, domain: &Domain, p: &Particles, pose: &Pose) -> Vec<f64> {
        // Layout of the summed buffer: per pressure probe (sum W P, sum W); per gauge its bin counts.
        // The max buffer holds per gauge the highest particle of each bin.
        let mut sum_at = Vec::with_capacity(self.specs.len());
        let mut max_at = Vec::with_capacity(self.specs.len());
        let (mut n_sum, mut n_max) = (0, 0);
        for b in &self.bins {
            sum_at.push(n_sum);
            max_at.push(n_max);
            match b {
                None => n_sum += 2,
                Some(b) => {
                    n_sum += b.n;
                    n_max += b.n;
                }
            }
        }
        let mut sums = vec![0.0; n_sum];
        let mut maxes = vec![f64::NEG_INFINITY; n_max];
        // World positions of the pressure probes at this pose.
        let world: Vec<Vec3> = self
            .specs
            .iter()
            .zip(&self.points)
            .map(|(s, x)| match s.frame {
                ProbeFrame::Tank => pose.to_world(x),
                ProbeFrame::Fixed => *x,
            })
            .collect();
        let l0 = self.l0;
        for i in 0..p.n_owned {
            if p.kind[i] != Kind::Fluid {
                continue;
            }
            let r = p.pos[i];
            let mut body = None;
            for (k, s) in self.specs.iter().enumerate() {
                match self.bins[k] {
                    None => {
                        let d = (r - world[k]).norm();
                        if d < self.re {
                            let w = kernel(d, self.re);
                            let o = sum_at[k];
                            sums[o] += w * (p.pressure[i] + self.rho_g * (r.y - world[k].y));
                            sums[o + 1] += w;
                        }
                    }
                    Some(b) => {
                        let q = match s.frame {
                            ProbeFrame::Tank => *body.get_or_insert_with(|| pose.to_body(&r)),
                            ProbeFrame::Fixed => r,
                        };
                        let g = self.points[k];
                        let in_column =
                            (q.x - g.x).abs() < l0 && (self.dim == 2 || (q.z - g.z).abs() < l0);
                        if !in_column {
                            continue;
                        }
                        let bin = ((q.y - b.y0) / l0).floor();
                        if bin >= 0.0 && (bin as usize) < b.n {
                            let bin = bin as usize;
                            sums[sum_at[k] + bin] += 1.0;
                            let m = &mut maxes[max_at[k] + bin];
                            *m = m.max(q.y);
                        }
                    }
                }
            }
        }
        domain.sum_f64s(&mut sums);
        domain.max_f64s(&mut maxes);
        self.specs
            .iter()
            .enumerate()
            .map(|(k, _)| match self.bins[k] {
                None => {
                    let (num, den) = (sums[sum_at[k]], sums[sum_at[k] + 1]);
                    if den > 0.0 {
                        (num / den).max(0.0)
                    } else {
                        0.0
                    }
                }
                Some(b) => {
                    let counts = &sums[sum_at[k]..sum_at[k] + b.n];
                    let top = &maxes[max_at[k]..max_at[k] + b.n];
                    surface_from_bins(counts, top, l0)
                }
            })
            .collect()
    }
}

/// The gauge rule on binned counts and per-bin maxima (see the module doc).
fn surface_from_bins(counts: &[f64], top: &[f64], l0: f64) -> f64 {
    let Some(first) = counts.iter().position(|&c| c > 0.0) else {
        return f64::NAN;
    };
    let mut last = first;
    let mut k = first + 1;
    while k < counts.len() {
        if counts[k] > 0.0 {
            last = k;
        } else if k > last + 1 {
            // Two empty bins in a row: the water column ends at `last`.
            break;
        }
        k += 1;
    }
    top[last] + 0.5 * l0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::fixtures::load;

    #[test]
    fn valid_probes_parse_with_tank_frame_default() {
        let c = load(
            r#"
[[probes]]
name = "p_left"
kind = "pressure"
position = [0.1, 0.05]
[[probes]]
name = "wg-mid"
kind = "wave_gauge"
frame = "fixed"
position = [0.45]
"#,
            &[],
        )
        .unwrap();
        assert_eq!(c.probes.len(), 2);
        assert_eq!(c.probes[0].frame, ProbeFrame::Tank);
        assert_eq!(c.probes[1].frame, ProbeFrame::Fixed);
        let p = Probes::from_case(&c, 0.031);
        assert_eq!(p.columns(), ["probe_p_left", "probe_wg-mid"]);
        assert_eq!(p.dry()[0], 0.0);
        assert!(p.dry()[1].is_nan());
    }

    #[test]
    fn gauge_rule_ignores_droplets_above_a_gap_and_tolerates_one_empty_bin() {
        let l0 = 0.01;
        // Bins 2..=5 occupied, bin 6 empty, bin 7 occupied (one gap tolerated), then 8, 9 empty and a
        // droplet in bin 12.
        let mut counts = vec![0.0; 15];
        let mut top = vec![f64::NEG_INFINITY; 15];
        for k in [2, 3, 4, 5, 7, 12] {
            counts[k] = 2.0;
            top[k] = k as f64 * l0 + 0.004;
        }
        let h = surface_from_bins(&counts, &top, l0);
        assert!((h - (0.074 + 0.005)).abs() < 1e-12, "{h}");
        assert!(surface_from_bins(&[0.0; 4], &[f64::NEG_INFINITY; 4], l0).is_nan());
    }
}
