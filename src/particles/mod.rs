//! Particle storage and the initial lattice of a rectangular tank.
//!
//! Arrays are structure-of-arrays. Indices `0..n_owned` are the particles this rank owns; indices from
//! `n_owned` on are ghosts copied from neighbouring slabs. With one rank there are no ghosts, but the
//! layout is the same, so the serial and the distributed code paths are one.

use crate::base::geometry::{Pose, TankBox, Vec3};
use crate::config::case::Case;

/// What a particle is.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Moves with the flow.
    Fluid = 0,
    /// Moves rigidly with the tank, carries pressure, takes part in the PPE.
    Wall = 1,
    /// Moves rigidly with the tank, completes the number density only (P = 0 in the gradient).
    Dummy = 2,
}

impl Kind {
    pub fn is_boundary(self) -> bool {
        self != Kind::Fluid
    }
}

pub use crate::config::footprint::BoundaryLayers;

#[derive(Debug, Clone, Default)]
pub struct Particles {
    pub dim: usize,
    /// Initial spacing, m.
    pub l0: f64,
    /// World-frame position, m (z = 0 in 2D).
    pub pos: Vec<Vec3>,
    /// World-frame velocity, m/s.
    pub vel: Vec<Vec3>,
    /// Body-frame position, m; fixed for boundary particles.
    pub body: Vec<Vec3>,
    /// Pressure, Pa.
    pub pressure: Vec<f64>,
    pub kind: Vec<Kind>,
    /// Stable global id.
    pub id: Vec<u64>,
    /// Particles `0..n_owned` are owned by this rank; the rest are ghosts.
    pub n_owned: usize,
}

/// Counts of a lattice, for `check` and the series.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct KindCounts {
    pub fluid: usize,
    pub wall: usize,
    pub dummy: usize,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn push(&mut self, body: Vec3, pos: Vec3, vel: Vec3, kind: Kind, id: u64) {
        self.body.push(body);
        self.pos.push(pos);
        self.vel.push(vel);
        self.pressure.push(0.0);
        self.kind.push(kind);
        self.id.push(id);
    }

    pub fn counts_owned(&self) -> KindCounts {
        let mut c = KindCounts::default();
        for k in &self.kind[..self.n_owned] {
            match k {
                Kind::Fluid => c.fluid += 1,
                Kind::Wall => c.wall += 1,
                Kind::Dummy => c.dummy += 1,
            }
        }
        c
    }

    /// Reorders the owned particles (ghosts are dropped) so that particle `k` becomes old particle
    /// `order[k]`; `order` is a permutation of `0..n_owned`.
    pub fn reorder_owned(&mut self, order: &[usize]) {
        debug_assert_eq!(order.len(), self.n_owned);
        self.truncate_ghosts();
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            let old = std::mem::take(v);
            v.extend(order.iter().map(|&k| old[k]));
        }
        apply(&mut self.pos, order);
        apply(&mut self.vel, order);
        apply(&mut self.body, order);
        apply(&mut self.pressure, order);
        apply(&mut self.kind, order);
        apply(&mut self.id, order);
    }

    /// Sorts the owned particles by the cell of side `cell` that holds them, so that neighbours sit close
    /// in memory; the order is a function of the positions alone. x (the tank's length and the slab
    /// axis) varies slowest and z (the short breadth) fastest, so a particle's neighbours span few rows.
    pub fn sort_by_cell(&mut self, cell: f64) {
        let n = self.n_owned;
        if n == 0 {
            return;
        }
        let (mut lo, mut hi) = (self.pos[0], self.pos[0]);
        for p in &self.pos[..n] {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let dims = (hi - lo) / cell;
        let (ny, nz) = (dims.y as u64 + 1, dims.z as u64 + 1);
        let key = |p: &Vec3| {
            let c = (p - lo) / cell;
            (c.x as u64 * ny + c.y as u64) * nz + c.z as u64
        };
        let mut order: Vec<usize> = (0..n).collect();
        // Fluid, walls and dummies stay in separate blocks (the loops over fluid stay dense); ties
        // are broken by id, so the order does not depend on the order before.
        order.sort_unstable_by_key(|&k| (self.kind[k] as u8, key(&self.pos[k]), self.id[k]));
        self.reorder_owned(&order);
    }

    /// Drops the ghosts, keeping the owned particles.
    /// Copies the owned particles into `dst` (reusing its storage): the cheap pre-step copy that a
    /// failed or retried step falls back on.
    pub fn copy_owned_to(&self, dst: &mut Particles) {
        let n = self.n_owned;
        dst.dim = self.dim;
        dst.l0 = self.l0;
        dst.pos.clear();
        dst.pos.extend_from_slice(&self.pos[..n]);
        dst.vel.clear();
        dst.vel.extend_from_slice(&self.vel[..n]);
        dst.body.clear();
        dst.body.extend_from_slice(&self.body[..n]);
        dst.pressure.clear();
        dst.pressure.extend_from_slice(&self.pressure[..n]);
        dst.kind.clear();
        dst.kind.extend_from_slice(&self.kind[..n]);
        dst.id.clear();
        dst.id.extend_from_slice(&self.id[..n]);
        dst.n_owned = n;
    }

    pub fn truncate_ghosts(&mut self) {
        let n = self.n_owned;
        self.pos.truncate(n);
        self.vel.truncate(n);
        self.body.truncate(n);
        self.pressure.truncate(n);
        self.kind.truncate(n);
        self.id.truncate(n);
    }

    /// Keeps only owned particles for which `keep` is true, preserving order.
    pub fn retain_owned(&mut self, keep: impl Fn(usize) -> bool) {
        self.truncate_ghosts();
        let mut w = 0;
        for r in 0..self.n_owned {
            if keep(r) {
                self.pos.swap(w, r);
                self.vel.swap(w, r);
                self.body.swap(w, r);
                self.pressure.swap(w, r);
                self.kind.swap(w, r);
                self.id.swap(w, r);
                w += 1;
            }
        }
        self.n_owned = w;
        self.truncate_ghosts();
    }
}

/// The inner box the wall lattice actually encloses: each side is a whole number of spacings,
/// round(side / l0) l0, so a tank size that is not a multiple of l0 is rounded (`check` prints it).
pub fn lattice_box(case: &Case) -> TankBox {
    let l0 = case.numerics.l0;
    let snap = |v: f64| (v / l0).round() * l0;
    TankBox {
        length: snap(case.tank.length),
        height: snap(case.tank.height),
        breadth: if case.dimension() == 3 {
            snap(case.tank.breadth)
        } else {
            case.tank.breadth
        },
        dim: case.dimension(),
        lid: case.tank.lid,
    }
}

/// The roll axis in the tank frame: mid-length of the wall lattice (see [`lattice_box`]), at the case's
/// axis height. With a length that is not a multiple of l0 the lattice is rounded, and the axis must stay
/// at its middle, or the water starts off-centre (at 8 mm the TC9 tank is 113 cells, 0.904 m).
pub fn roll_axis(case: &Case) -> Vec3 {
    Vec3::new(0.5 * lattice_box(case).length, case.tank.axis_height, 0.0)
}

/// Builds the initial particles of a case: fluid on the lattice of spacing l0, then wall and dummy layers.
/// Fluid ids come first (0..n_fluid), then boundary ids, in lattice order, so ids are the same whatever
/// the number of ranks. `pose0` places the tank; the water is filled level in the world frame to the
/// volume it has at zero heel, so a heeled start is at rest.
pub fn build_lattice(case: &Case, pose0: &Pose) -> (Particles, BoundaryLayers) {
    let dim = case.dimension();
    let l0 = case.numerics.l0;
    let t = &case.tank;
    let re_max = case
        .numerics
        .re_laplacian
        .max(case.numerics.re_number_density);
    let layers = BoundaryLayers::for_radii(case.numerics.re_number_density, re_max);
    let nx = (t.length / l0).round() as i64;
    let ny = (t.height / l0).round() as i64;
    let nz = if dim == 3 {
        (t.breadth / l0).round() as i64
    } else {
        1
    };
    let mut p = Particles {
        dim,
        l0,
        ..Default::default()
    };
    let coord = |i: i64| (i as f64 + 0.5) * l0;
    let zc = |k: i64| if dim == 3 { coord(k) } else { 0.0 };

    // Fluid.
    if case.has_fluid() {
        let [x0, x1] = case.fluid_region_x();
        let x1 = x1.min(nx as f64 * l0);
        let in_region = |x: f64, y: f64| x > x0 && x < x1 && y > 0.0 && y < t.height;
        let level_count = |level: f64| -> usize {
            let mut n = 0;
            for i in 0..nx {
                for j in 0..ny {
                    let b = Vec3::new(coord(i), coord(j), 0.0);
                    if in_region(b.x, b.y) && pose0.to_world(&b).y < level {
                        n += 1;
                    }
                }
            }
            n
        };
        let fill = case.fluid.fill_height;
        let mut level = fill;
        if pose0.phi != 0.0 {
            // The same number of particle columns as the level fill, found by bisection on the level.
            let target = {
                let mut n = 0;
                for i in 0..nx {
                    for j in 0..ny {
                        if in_region(coord(i), coord(j)) && coord(j) < fill {
                            n += 1;
                        }
                    }
                }
                n
            };
            let (mut lo, mut hi) = (
                pose0.center.y - 2.0 * t.length,
                pose0.center.y + 2.0 * t.length,
            );
            for _ in 0..100 {
                let mid = 0.5 * (lo + hi);
                if level_count(mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            level = hi;
        }
        // The top `staggered_rows` rows of the fill, every other one from the second: no particle
        // square above another there, where the P_min repulsion shears square stacking (docs/stability.md
        // section 14). A shifted row's last particle would sit at x1, on the wall surface: it is left out.
        let top_row = (fill / l0).round() as i64 - 1;
        let staggered_rows = case.fluid.staggered_rows as i64;
        let staggered = |j: i64| j > top_row - staggered_rows && (top_row - j) % 2 == 1;
        let mut id = 0u64;
        // Without fluid.region_z the fluid fills the lattice's breadth (round(breadth / l0) cells, like x):
        // 62 mm at 4 mm is 15.5 l0, and cutting at the breadth itself left an empty column at the back wall.
        let [z0, z1] = case.fluid.region_z.unwrap_or([0.0, nz as f64 * l0]);
        for k in 0..nz {
            if dim == 3 && !(zc(k) > z0 && zc(k) < z1) {
                continue;
            }
            for j in 0..ny {
                for i in 0..nx {
                    let mut b = Vec3::new(coord(i), coord(j), zc(k));
                    if staggered(j) {
                        b.x += 0.5 * l0;
                        if b.x > x1 - 0.75 * l0 {
                            continue;
                        }
                    }
                    let w = pose0.to_world(&b);
                    let inside = if pose0.phi == 0.0 {
                        in_region(b.x, b.y) && b.y < fill
                    } else {
                        in_region(b.x, b.y) && w.y < level
                    };
                    if inside {
                        p.push(b, w, Vec3::zeros(), Kind::Fluid, id);
                        id += 1;
                    }
                }
            }
        }
    }

    // Boundary: lattice points outside the inner box, within the layer count (Chebyshev depth).
    let nl = (layers.wall + layers.dummy) as i64;
    let depth = |i: i64, n: i64| -> i64 {
        if i < 0 {
            -i
        } else if i >= n {
            i - n + 1
        } else {
            0
        }
    };
    let top = if t.lid { ny + nl } else { ny };
    let (kz0, kz1) = if dim == 3 { (-nl, nz + nl) } else { (0, 1) };
    let mut id = p.len() as u64;
    for k in kz0..kz1 {
        for j in -nl..top {
            for i in -nl..nx + nl {
                let dz = if dim == 3 { depth(k, nz) } else { 0 };
                let d = depth(i, nx).max(depth(j, ny)).max(dz);
                if d == 0 {
                    continue;
                }
                let kind = if d as usize <= layers.wall {
                    Kind::Wall
                } else {
                    Kind::Dummy
                };
                let b = Vec3::new(coord(i), coord(j), zc(k));
                let w = pose0.to_world(&b);
                let v = pose0.rigid_velocity(&w);
                p.push(b, w, v, kind, id);
                id += 1;
            }
        }
    }
    p.n_owned = p.len();
    (p, layers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::footprint::estimate;
    use std::path::Path;

    fn case(file: &str, set: &[&str]) -> Case {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cases")
            .join(file);
        Case::load(&path, &set).unwrap()
    }

    /// The estimate's particle counts are the lattice generator's, for level starts in 2D and 3D with
    /// and without a lid, with a partial fluid region (dam break), with staggered top rows, and with a
    /// length that is not a multiple of l0 (0.9 m at 8 mm is 112.5 cells): the count is what the memory
    /// scales with, so it must be exact, not a fit.
    #[test]
    fn counts_match_the_lattice_generator() {
        for (file, set) in [
            ("antiroll_2d.toml", vec!["numerics.l0=0.008"]),
            ("antiroll_2d.toml", vec!["numerics.l0=0.004"]),
            ("dam_break_2d.toml", vec![]),
            ("hydrostatic_2d.toml", vec![]),
            ("antiroll.toml", vec!["numerics.l0=0.016"]),
            ("hydrostatic_3d.toml", vec![]),
            ("still_water_2d.toml", vec!["fluid.staggered_rows=5"]),
            ("hydrostatic_3d.toml", vec!["fluid.staggered_rows=4"]),
        ] {
            let c = case(file, &set);
            let pose = Pose::new(0.0, 0.0, roll_axis(&c));
            let (p, _) = build_lattice(&c, &pose);
            let k = p.counts_owned();
            let f = estimate(&c);
            assert_eq!(f.fluid, k.fluid as f64, "{file} {set:?}: fluid");
            assert_eq!(
                f.boundary,
                (k.wall + k.dummy) as f64,
                "{file} {set:?}: boundary"
            );
            assert!(f.active <= f.particles(), "{file}");
        }
    }

    /// `fluid.staggered_rows = 3` on the 2D still-water tank (23 rows of 225): the top row and the third
    /// keep the lattice's x = (i + 1/2) l0, the second is shifted to (i + 1) l0 and drops the particle
    /// that would sit on the far wall, and the rows below are untouched. Asking for more rows than the
    /// fill holds is an error that names the key.
    #[test]
    fn staggered_rows_shift_every_other_top_row() {
        let c = case("still_water_2d.toml", &["fluid.staggered_rows=3"]);
        let l0 = c.numerics.l0;
        let pose = Pose::new(0.0, 0.0, roll_axis(&c));
        let (p, _) = build_lattice(&c, &pose);
        let row = |j: i64| -> Vec<f64> {
            let mut xs: Vec<f64> = (0..p.len())
                .filter(|&k| p.kind[k] == Kind::Fluid && (p.pos[k].y / l0).floor() as i64 == j)
                .map(|k| p.pos[k].x / l0)
                .collect();
            xs.sort_by(f64::total_cmp);
            xs
        };
        for (j, count, first) in [
            (22, 225, 0.5),
            (21, 224, 1.0),
            (20, 225, 0.5),
            (19, 225, 0.5),
        ] {
            let xs = row(j);
            assert_eq!(xs.len(), count, "row {j}");
            assert!(
                (xs[0] - first).abs() < 1e-9,
                "row {j} starts at {} l0",
                xs[0]
            );
            assert!(
                xs.windows(2).all(|w| (w[1] - w[0] - 1.0).abs() < 1e-9),
                "row {j}"
            );
        }
        assert_eq!(p.counts_owned().fluid, 23 * 225 - 1);
        let set = vec!["fluid.staggered_rows=24".to_string()];
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/still_water_2d.toml");
        let err = Case::load(&path, &set).unwrap_err().to_string();
        assert!(err.contains("fluid.staggered_rows"), "{err}");
    }
}
