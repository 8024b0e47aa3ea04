//! Number density and free surface at r* (docs/method.md, "Number density" and "Free surface by
//! particle asymmetry"), the number-density collapse test, and the surface particles' Dirichlet values.
//!
//! The per-particle tests are pure functions of positions and neighbour lists, so they are tested on
//! small lattices without MPI or PETSc.

use crate::base::geometry::{Pose, TankBox, Vec3};
use crate::mps::fault;
use crate::mps::operators::{kernel, LatticeConstants, NearPairs};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::Kind;
use crate::solver::stages::Timed;

/// Number density n_i = sum_j W(r_ij) and asymmetry F_i = D/n0 sum_j (r_i - r_j)/r_ij W(r_ij) of
/// particle i over its `pairs` with a positive weight (the number-density radius); `d_over_n0` is D/n0.
/// F points away from the crowded side.
pub fn density_and_asymmetry(
    pos: &[Vec3],
    i: usize,
    pairs: &mut NearPairs,
    d_over_n0: f64,
) -> (f64, Vec3) {
    let pi = pos[i];
    let (mut n, mut f) = (0.0, Vec3::zeros());
    pairs.set_w_over_r();
    let found = pairs.j().iter().zip(pairs.w()).zip(pairs.quotient());
    for ((&j, &w), &w_over_r) in found {
        if w > 0.0 {
            n += w;
            f -= (pos[j as usize] - pi) * w_over_r;
        }
    }
    (n, f * d_over_n0)
}

/// The asymmetry of fluid particle i for the surface test with mirror walls
/// (`surface_walls = "mirror"`): over its fluid `pairs` and their images across each inner wall
/// surface within re of i (i's own image included), F_i = D/n0 sum_j (r_i - r_j)/r_ij W(r_ij). An image
/// lies no closer to i than its particle, so the pairs within re hold every image within re. The
/// inward normals `walls` are world vectors with i's distance to each surface. Wall and dummy
/// particles take no part: beside a wall the dry wall above the water would fill the upper side.
/// In a corner the images across two or three surfaces count too.
pub fn mirrored_asymmetry(
    pos: &[Vec3],
    kind: &[Kind],
    i: usize,
    pairs: &NearPairs,
    walls: &[(Vec3, f64)],
    re: f64,
    d_over_n0: f64,
) -> Vec3 {
    let pi = pos[i];
    // The term of an image at `d` = r_i - r_image.
    let image = |d: Vec3| {
        let r = d.norm();
        if r > 0.0 && r < re {
            d * (kernel(r, re) / r)
        } else {
            Vec3::zeros()
        }
    };
    // Every non-empty set of the surfaces (they are orthogonal, so the reflections commute): one
    // image per surface, and in a corner the images across two or three of them.
    let sets = 1usize << walls.len();
    let offset = |d: &Vec3, set: usize| -> Vec3 {
        let mut o = *d;
        for (k, &(n, d_i)) in walls.iter().enumerate() {
            if set & (1 << k) != 0 {
                o += n * (2.0 * (d_i - d.dot(&n)));
            }
        }
        o
    };
    let mut f = Vec3::zeros();
    for set in 1..sets {
        f += image(offset(&Vec3::zeros(), set));
    }
    let found = pairs.j().iter().zip(pairs.w()).zip(pairs.quotient());
    for ((&j, &w), &w_over_r) in found {
        let j = j as usize;
        if w <= 0.0 || kind[j] != Kind::Fluid {
            continue;
        }
        let d = pi - pos[j];
        f += d * w_over_r;
        for set in 1..sets {
            f += image(offset(&d, set));
        }
    }
    f * d_over_n0
}

/// The inner wall surfaces within `re` of body-frame point `b`, into `out` (cleared first): their
/// inward normals in the world frame (through `pose`) and the distances to them.
pub fn walls_within(b: &Vec3, tank: &TankBox, pose: &Pose, re: f64, out: &mut Vec<(Vec3, f64)>) {
    let upper = [tank.length, tank.height, tank.breadth];
    let axes = if tank.dim == 3 { 3 } else { 2 };
    out.clear();
    for a in 0..axes {
        let has_upper = a != 1 || tank.lid;
        for (d, inward) in [(b[a], 1.0), (upper[a] - b[a], -1.0)] {
            if (inward < 0.0 && !has_upper) || d <= 0.0 || d >= re {
                continue;
            }
            let mut n = Vec3::zeros();
            n[a] = inward;
            out.push((pose.vector_to_world(&n), d));
        }
    }
}

/// The free-surface test: a particle is on the surface (Dirichlet) when |F_i| > alpha |F0| or, the
/// pre-test for splashes, n_i < beta n0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceTest {
    /// beta n0.
    pub n_min: f64,
    /// alpha |F0|.
    pub f_max: f64,
}

impl SurfaceTest {
    pub fn new(nd: &LatticeConstants, alpha: f64, beta: f64) -> SurfaceTest {
        SurfaceTest {
            n_min: beta * nd.n0,
            f_max: alpha * nd.f0,
        }
    }

    #[inline]
    pub fn is_surface(&self, n: f64, f: &Vec3) -> bool {
        n < self.n_min || f.norm() > self.f_max
    }
}

/// True when one of `nbrs` is fluid within squared distance `r2` of particle i: a wall particle takes
/// part in the PPE then.
pub fn touches_fluid(pos: &[Vec3], kind: &[Kind], i: usize, nbrs: &[u32], r2: f64) -> bool {
    let pi = pos[i];
    nbrs.iter()
        .any(|&j| kind[j as usize] == Kind::Fluid && (pos[j as usize] - pi).norm_squared() < r2)
}

impl Fluid<'_> {
    /// The number density n*_i, the asymmetry F_i and the surface flag of each owned particle in the
    /// scene at r* (dummies complete their neighbours' density but take none; walls take none either
    /// unless walls solve the PPE), and which walls are active. Keeps the pairs within the
    /// number-density radius and their weights for the later phases.
    pub(super) fn density_and_surface(&mut self, report: &mut StepReport) {
        let t_ops = Timed::start(&self.stages, |s| s.operators);
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        self.number_density.clear();
        self.number_density.resize(n_local, 0.0);
        self.surface.clear();
        self.surface.resize(n_local, false);
        self.active_wall.clear();
        self.active_wall.resize(n_local, false);
        self.asymmetry.clear();
        self.asymmetry.resize(n_local, Vec3::zeros());
        let re_nd = self.nd.re;
        let test = SurfaceTest::new(&self.nd, self.params.alpha, self.params.beta);
        let d_over_n0 = self.params.dim as f64 / self.nd.n0;
        let lap_re2 = self.lap.re * self.lap.re;
        let (pos, kind) = (&self.p.pos, &self.p.kind);
        // The pairs of the number-density radius are kept with their weights, and the density and
        // asymmetry summed over them while they are at hand. With extrapolated wall pressure nothing
        // reads a wall's pairs, density, asymmetry or flag (crate::mps::step::Fluid::build_lists), so
        // a wall then keeps an empty list and only learns whether it is active.
        let walls_solve = self.params.wall_ppe;
        let mirror = self.pose.filter(|_| self.params.surface_mirror_walls);
        self.near.clear();
        let mut pairs = NearPairs::default();
        let mut walls = Vec::new();
        for i in 0..self.nbrs.start.len().saturating_sub(1) {
            let owned_in_scene = i < n_owned && self.in_scene[i];
            if kind[i] == Kind::Wall {
                self.active_wall[i] =
                    owned_in_scene && touches_fluid(pos, kind, i, self.nbrs.of(i), lap_re2);
                if !walls_solve {
                    self.near.push_empty();
                    continue;
                }
            }
            pairs.gather(pos, &pos[i], self.nbrs.of(i), re_nd);
            self.near.push_list(&pairs);
            if !owned_in_scene || kind[i] == Kind::Dummy {
                continue;
            }
            let (n, f) = density_and_asymmetry(pos, i, &mut pairs, d_over_n0);
            self.number_density[i] = n;
            walls.clear();
            if let Some(pose) = mirror.filter(|_| kind[i] == Kind::Fluid) {
                walls_within(&pose.to_body(&pos[i]), &self.tank, &pose, re_nd, &mut walls);
            }
            self.surface[i] = if walls.is_empty() {
                test.is_surface(n, &f)
            } else {
                let f_test = mirrored_asymmetry(pos, kind, i, &pairs, &walls, re_nd, d_over_n0);
                test.is_surface(n, &f_test)
            };
            self.asymmetry[i] = f;
        }
        report.operators_s += t_ops.stop();
    }

    /// The number-density collapse criterion (crate::mps::fault): a fluid particle with n < 0.35 n0 while
    /// surrounded sits in a hole; many at once stop the run. A collapse is global, so every rank decides
    /// it together here. Collective.
    pub(super) fn check_collapse(
        &self,
        domain: &Domain,
        step: u64,
        time: f64,
    ) -> Result<(), StepError> {
        let (mut holes, mut fluid_here) = (0u64, 0u64);
        let mut emptiest: Option<(f64, u64, Vec3)> = None;
        for i in 0..self.p.n_owned {
            if !self.in_scene[i] || self.p.kind[i] != Kind::Fluid {
                continue;
            }
            fluid_here += 1;
            let (n, count) = (self.number_density[i], self.near.of(i).0.len());
            if fault::density_collapsed(n, count, self.nd.n0, self.count0) {
                holes += 1;
                if emptiest.is_none_or(|e| -n > e.0) {
                    emptiest = Some((-n, self.p.id[i], self.p.pos[i]));
                }
            }
        }
        let (holes, fluid_total) = fault::sum_pair(domain, holes, fluid_here);
        if !fault::collapse_is_global(holes, fluid_total) {
            return Ok(());
        }
        let at = fault::global_argmax(domain, emptiest);
        let l = at.unwrap_or(fault::Located {
            value: f64::NAN,
            id: u64::MAX,
            pos: Vec3::zeros(),
            rank: 0,
        });
        Err(StepError::DensityCollapse {
            holes,
            fluid: fluid_total,
            id: l.id,
            x: l.pos.x,
            y: l.pos.y,
            z: l.pos.z,
            ratio: -l.value / self.nd.n0,
            count0: self.count0,
            rank: l.rank,
            step,
            time,
        })
    }

    /// The surface particles' Dirichlet values, P = 0 (docs/method.md), or with `half_spacing`
    /// P = max(0, -rho (l0/2) g . F/|F|): the zero lies l0/2 outside the particle along the outward
    /// normal, with the hydrostatic gradient there. A free-falling drop has none, so particles below half
    /// the lattice density keep 0. Ghosts included.
    pub(super) fn surface_pressure(&mut self, domain: &Domain) -> Result<(), StepError> {
        let (n_local, n_owned) = (self.p.len(), self.p.n_owned);
        self.dirichlet.clear();
        self.dirichlet.resize(n_local, 0.0);
        let prm = &self.params;
        if !prm.surface_half_spacing {
            return Ok(());
        }
        let gvec = Vec3::new(0.0, -prm.gravity, 0.0);
        for i in 0..n_owned {
            let f = self.asymmetry[i];
            if self.surface[i]
                && self.p.kind[i] == Kind::Fluid
                && self.number_density[i] >= 0.5 * self.nd.n0
                && f.norm() > 0.0
            {
                let outward = f / f.norm();
                self.dirichlet[i] = (-0.5 * prm.l0 * prm.density * gvec.dot(&outward)).max(0.0);
            }
        }
        domain.update_ghosts_f64(&mut self.dirichlet, n_owned)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mps::neighbors::NeighborList;

    /// Surface flags of every particle of `pos` with the cases' defaults: radius 3.1 l0, alpha = 0.9,
    /// beta = 0.8, in 2D.
    fn flags(pos: &[Vec3], l0: f64) -> Vec<bool> {
        let nd = LatticeConstants::new(2, l0, 3.1);
        let mut nl = NeighborList::default();
        nl.build(pos, |_| true, |_| true, nd.re, 2);
        let test = SurfaceTest::new(&nd, 0.9, 0.8);
        let mut pairs = NearPairs::default();
        (0..pos.len())
            .map(|i| {
                pairs.gather(pos, &pos[i], nl.of(i), nd.re);
                let (n, f) = density_and_asymmetry(pos, i, &mut pairs, 2.0 / nd.n0);
                test.is_surface(n, &f)
            })
            .collect()
    }

    /// A flat free surface: in a block of lattice fluid 31 wide and 13 deep, away from the sides and the
    /// bottom by more than the radius, the top layer is flagged and every layer below it is not.
    #[test]
    fn flat_surface_flags_the_top_layer_only() {
        let l0 = 0.01;
        let mut pos = Vec::new();
        let mut ij = Vec::new();
        for j in -12i32..=0 {
            for i in -15i32..=15 {
                pos.push(Vec3::new(i as f64 * l0, j as f64 * l0, 0.0));
                ij.push((i, j));
            }
        }
        let f = flags(&pos, l0);
        let mut checked = 0;
        for (k, &(i, j)) in ij.iter().enumerate() {
            if i.abs() <= 11 && j >= -8 {
                assert_eq!(f[k], j == 0, "particle ({i}, {j})");
                checked += 1;
            }
        }
        assert_eq!(checked, 23 * 9);
    }

    /// The contact line and the corner with mirror walls: water 40 l0 wide and 12 deep on the bottom
    /// (y = 0) against a wall at x = 0 (inner surfaces; three layers of wall particles, the side wall
    /// rising 6 l0 above the water), in a tank tilted by 0.3 rad. The mirrored asymmetry flags the
    /// whole top layer, the wall column too, and none of the rows below within 8 l0 of the wall, the
    /// corner included, as the flat surface test does in the open; deeper than re the asymmetry vanishes.
    #[test]
    fn mirror_walls_flag_the_contact_line() {
        let l0 = 0.01;
        let pose = Pose::new(0.3, 0.0, Vec3::new(0.2, 0.5, 0.0));
        let tank = TankBox {
            length: 1.0,
            height: 1.0,
            breadth: 0.1,
            dim: 2,
            lid: false,
        };
        let (mut pos, mut kind, mut ij) = (Vec::new(), Vec::new(), Vec::new());
        for j in -3..18i32 {
            for i in -3..40i32 {
                let fluid = i >= 0 && j >= 0;
                if fluid && j >= 12 {
                    continue;
                }
                let b = Vec3::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0, 0.0);
                pos.push(pose.to_world(&b));
                kind.push(if fluid { Kind::Fluid } else { Kind::Wall });
                ij.push((i, j));
            }
        }
        let nd = LatticeConstants::new(2, l0, 3.1);
        let mut nl = NeighborList::default();
        nl.build(&pos, |_| true, |_| true, nd.re, 2);
        let test = SurfaceTest::new(&nd, 0.9, 0.8);
        let mut pairs = NearPairs::default();
        let (mut walls, mut checked) = (Vec::new(), 0);
        for (k, &(i, j)) in ij.iter().enumerate() {
            if kind[k] != Kind::Fluid || i > 8 {
                continue;
            }
            pairs.gather(&pos, &pos[k], nl.of(k), nd.re);
            let (n, _) = density_and_asymmetry(&pos, k, &mut pairs, 2.0 / nd.n0);
            walls_within(&pose.to_body(&pos[k]), &tank, &pose, nd.re, &mut walls);
            let expected = usize::from(i <= 2) + usize::from(j <= 2);
            assert_eq!(walls.len(), expected, "particle ({i}, {j})");
            let f = mirrored_asymmetry(&pos, &kind, k, &pairs, &walls, nd.re, 2.0 / nd.n0);
            assert_eq!(
                test.is_surface(n, &f),
                j == 11,
                "particle ({i}, {j}): |F| {}",
                f.norm()
            );
            // More than re below the top, the fluid and its images fill the whole support.
            if j <= 7 {
                assert!(
                    f.norm() < 1e-9 * nd.f0.max(1.0),
                    "particle ({i}, {j}): |F| {}",
                    f.norm()
                );
            }
            checked += 1;
        }
        assert_eq!(checked, 9 * 12);
    }

    /// An isolated drop (a 3 x 3 lattice block): every particle is on its surface.
    #[test]
    fn isolated_drop_is_all_surface() {
        let l0 = 0.01;
        let pos: Vec<Vec3> = (0..9)
            .map(|k| Vec3::new((k % 3) as f64 * l0, (k / 3) as f64 * l0, 0.0))
            .collect();
        assert!(flags(&pos, l0).iter().all(|&s| s));
    }
}
