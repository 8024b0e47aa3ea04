//! The pressure Poisson equation of docs/method.md ("Pressure Poisson equation"), written as
//! -<lap P>_i + P_i/(c dt)^2 = -(1 - gamma) rho/dt <div u*>_i + gamma rho/dt^2 (n*_i - n0)/n0 + P^n_i/(c dt)^2
//! with the default source and Laplacian (`numerics.ppe_source` and `numerics.ppe_laplacian` choose
//! Khayyer & Gotoh's, crate::mps::higher_order; the compressibility term P/(c dt)^2 keeps clusters cut
//! off from the surface solvable; docs/method.md "The pressure Poisson equation"):
//! the particles' roles in it and the row of one particle, a pure function of slices ([`build_row`]),
//! tested on configurations computed by hand. `crate::mps::ppe_system` numbers, assembles and solves.

use crate::base::geometry::Vec3;
use crate::mps::higher_order::{ecs_source, hl_weight, hs_divergence};
use crate::mps::operators::divergence;
use crate::mps::step::StepError;
use crate::solver::petsc::PetscInt;

/// Code of a particle that takes its pressure from the surface (P = its Dirichlet value): its
/// neighbours' rows move its share to the right-hand side.
pub const DIRICHLET: i32 = -1;
/// Code of a particle outside the PPE (a dummy, an inactive wall, a wall whose pressure is extrapolated,
/// a boundary particle out of the scene): its neighbours' rows leave it out, a zero-gradient boundary.
pub const NEUMANN: i32 = -2;
/// Code of a wall particle above the water with `dry_walls = "air"` (no fluid within the Laplacian
/// radius higher than l0/2 below it): outside the PPE like [`NEUMANN`], but the rows count it as air
/// at P = 0, and the gradient leaves it out.
pub const DRY_WALL: i32 = -3;

/// A particle's part in the PPE. Stored as one `i32` per local particle, the code, so the ghost
/// exchange carries it: an unknown's global row (>= 0), [`DIRICHLET`] or [`NEUMANN`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PpeRole {
    Unknown(i32),
    Dirichlet,
    Neumann,
}

impl PpeRole {
    #[inline]
    pub fn of(code: i32) -> PpeRole {
        match code {
            c if c >= 0 => PpeRole::Unknown(c),
            DIRICHLET => PpeRole::Dirichlet,
            _ => PpeRole::Neumann,
        }
    }

    #[inline]
    pub fn is_unknown(self) -> bool {
        matches!(self, PpeRole::Unknown(_))
    }
}

/// This rank's first global row, `offset`, after checking that all `global` unknowns can be numbered
/// with the 32-bit index the codes and PETSc use (every rank sees the same `global`, so all fail
/// together).
pub fn checked_first_row(offset: u64, global: u64) -> Result<i32, StepError> {
    let too_many = || StepError::TooManyUnknowns {
        count: global,
        max: i32::MAX as u64,
    };
    if global > i32::MAX as u64 {
        return Err(too_many());
    }
    i32::try_from(offset).map_err(|_| too_many())
}

/// The per-particle data a row reads: local particles, ghosts included.
#[derive(Debug, Clone, Copy)]
pub struct RowData<'a> {
    pub pos: &'a [Vec3],
    /// u*, m/s.
    pub vel: &'a [Vec3],
    /// [`PpeRole`] codes.
    pub code: &'a [i32],
    /// Dirichlet values of the surface particles, Pa.
    pub dirichlet: &'a [f64],
    /// n* (number-density radius).
    pub number_density: &'a [f64],
    /// P^n, Pa.
    pub pressure: &'a [f64],
    /// rho (g - a) at the wall and dummy particles, zero at the fluid (`ppe_walls = "hydrostatic"`);
    /// None leaves those neighbours out of the rows (dP/dn = 0).
    pub head: Option<&'a [Vec3]>,
}

/// The constants of the rows of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowConstants {
    /// 2D/(n0 lambda0) of the Laplacian radius, 1/m^2.
    pub lap_factor: f64,
    /// Laplacian radius, m (the radius of the pairs handed to [`build_row`]).
    pub re_lap: f64,
    /// D/n0 of the number-density radius (divergence).
    pub d_over_n0: f64,
    /// n0 of the number-density radius (source term).
    pub n0: f64,
    /// 1/(c dt)^2, 1/m^2.
    pub kc: f64,
    pub gamma: f64,
    /// kg/m^3.
    pub rho: f64,
    /// s.
    pub dt: f64,
    /// n0 of the Laplacian radius with `ppe_surface = "filled"`: a row beside the surface counts the
    /// missing share n0 - sum_j W(r_ij) of its support as neighbours at P = 0 (with HL, of its
    /// weights K).
    pub filled_n0: Option<f64>,
    /// The Laplacian's pair weight.
    pub lap_weight: LapWeight,
    /// The source's form.
    pub source: SourceForm,
}

/// The Laplacian's pair weight, from the pair's W of the Laplacian radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LapWeight {
    /// W itself (Koshizuka & Oka).
    Standard,
    /// HL's K = W'' + (D - 3) W'/r (crate::mps::higher_order) of the radius `re`.
    HigherOrder { re: f64, dim: usize },
}

impl LapWeight {
    #[inline]
    fn of(self, w: f64) -> f64 {
        match self {
            LapWeight::Standard => w,
            LapWeight::HigherOrder { re, dim } => hl_weight(w, re, dim),
        }
    }
}

/// The source's form (crate::mps::higher_order for HS and ECS).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourceForm {
    /// (1 - gamma) rho/dt <div u*> - gamma rho/dt^2 (n* - n0)/n0.
    Mixed,
    /// The same with HS's divergence, of the number-density radius `re` and prefactor `factor`.
    Hs { re: f64, factor: f64 },
    /// ECS on HS's divergence; gamma is not read.
    Ecs { re: f64, factor: f64 },
}

impl RowConstants {
    /// b of lap P = b at particle i: the source `source` names, from the divergence over the pairs
    /// `near` of the number-density radius and the compression (n*_i - n0)/n0.
    fn source_term(&self, d: &RowData, i: usize, near: (&[u32], &[f64])) -> f64 {
        let compress = (d.number_density[i] - self.n0) / self.n0;
        let (div, gamma) = match self.source {
            SourceForm::Mixed => (
                divergence(d.pos, d.vel, i, near.0, near.1, self.d_over_n0),
                self.gamma,
            ),
            SourceForm::Hs { re, factor } => {
                (hs_divergence(d.pos, d.vel, i, near, re, factor), self.gamma)
            }
            SourceForm::Ecs { re, factor } => {
                let div = hs_divergence(d.pos, d.vel, i, near, re, factor);
                return ecs_source(self.rho, self.dt, div, compress);
            }
        };
        (1.0 - gamma) * self.rho / self.dt * div - gamma * self.rho / (self.dt * self.dt) * compress
    }
}

/// The row of unknown i into `row` (column, value), sorted by column, and its right-hand side.
/// Diagonal 1/(c dt)^2 + sum_j a_ij with a_ij = 2D/(n0 lambda0) W(r_ij) over the pairs `lap`
/// (neighbours, weights W(r_ij) of the Laplacian radius) that are not [`NEUMANN`]; off-diagonal -a_ij
/// for an unknown j; a Dirichlet j's share a_ij P_j goes to the right-hand side, which is
/// -[(1 - gamma) rho/dt <div u*>_i - gamma rho/dt^2 (n*_i - n0)/n0] + P^n_i/(c dt)^2 + sum_Dirichlet a_ij P_j,
/// the divergence over the pairs `near` (neighbours, weights) of the number-density radius. With a
/// `head`, a [`NEUMANN`] wall or dummy j adds a_ij (P_j - P_i) with P_j - P_i = head_j . (r_j - r_i)
/// (known) to the right-hand side: the Neumann condition dP/dn = rho (g - a) . n that the extrapolated
/// wall pressure and the gradient use. With `filled_n0` and a [`DIRICHLET`] j among the pairs, the
/// support's missing share n0 - sum_j W(r_ij) (all pairs, walls included) enters as neighbours at
/// P = 0: the diagonal gains its a. A [`DRY_WALL`] j is air: a neighbour at P = 0 (the diagonal gains
/// a_ij, no head), and like a Dirichlet neighbour it brings in the missing share.
pub fn build_row(
    d: &RowData,
    c: &RowConstants,
    i: usize,
    near: (&[u32], &[f64]),
    lap: (&[u32], &[f64]),
    row: &mut Vec<(PetscInt, f64)>,
) -> f64 {
    let mut diag = c.kc;
    let mut known = 0.0;
    row.clear();
    row.push((d.code[i], 0.0));
    let mut support = 0.0;
    let mut beside_air = false;
    for (&j, &w) in lap.0.iter().zip(lap.1) {
        let j = j as usize;
        let wl = c.lap_weight.of(w);
        support += wl;
        let role = PpeRole::of(d.code[j]);
        if d.code[j] == DRY_WALL {
            diag += c.lap_factor * wl;
            beside_air = true;
            continue;
        }
        if role == PpeRole::Neumann {
            if let Some(head) = d.head {
                known += c.lap_factor * wl * head[j].dot(&(d.pos[j] - d.pos[i]));
            }
            continue;
        }
        if wl > 0.0 {
            let a = c.lap_factor * wl;
            diag += a;
            match role {
                PpeRole::Unknown(col) => row.push((col, -a)),
                _ => known += a * d.dirichlet[j],
            }
        }
        beside_air |= role == PpeRole::Dirichlet;
    }
    if let Some(n0) = c.filled_n0 {
        if beside_air {
            diag += c.lap_factor * (n0 - support).max(0.0);
        }
    }
    row[0].1 = diag;
    // The lists' id order usually gives the columns in order already: then the diagonal only moves
    // to its place.
    if row[1..].is_sorted_by_key(|e| e.0) {
        let at = row[1..].partition_point(|e| e.0 < row[0].0);
        row[..=at].rotate_left(1);
    } else {
        row.sort_unstable_by_key(|e| e.0);
    }
    -c.source_term(d, i, near) + c.kc * d.pressure[i] + known
}

/// The velocities the source's divergence reads with `ppe_walls = "predicted"`: u_j, and at each
/// [`NEUMANN`] wall or dummy u_j + dt (g - a_j) = u_j + `lift` head_j (lift = dt / rho). Water at rest
/// on a resting wall has u* = dt g after the predictor, and so has the wall here, so the pair adds
/// nothing: the rows' head already holds the wall's support of the weight, and the walls' own velocity
/// would count it again as water running into the wall (docs/stability.md section 13). Water that
/// moves toward a wall still adds its approach.
pub fn predicted_velocities(
    vel: &[Vec3],
    code: &[i32],
    head: &[Vec3],
    lift: f64,
    out: &mut Vec<Vec3>,
) {
    out.clear();
    out.extend(vel.iter().zip(code).zip(head).map(|((&u, &k), &h)| {
        if PpeRole::of(k) == PpeRole::Neumann {
            u + h * lift
        } else {
            u
        }
    }));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mps::operators::NearPairs;

    /// One row computed by hand. With re = 17/7 the kernel is W(1) = 1 and W(2) = 3/17 (exact in
    /// rationals; 1e-12 relative covers the round-off of evaluating it). Particle 0 at the origin has: an
    /// unknown at (1, 0), a Dirichlet neighbour at (0, 1) with P = 50, a Neumann one at (-1, 0), an
    /// unknown at (0, -2), and an unknown at (3, 0) beyond the Laplacian radius.
    #[test]
    fn ppe_row_by_hand() {
        let pos = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, -2.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
        ];
        let vel = [
            Vec3::zeros(),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::zeros(),
            Vec3::zeros(),
        ];
        let code = [5, 7, DIRICHLET, NEUMANN, 3, 9];
        let dirichlet = [0.0, 0.0, 50.0, 0.0, 0.0, 0.0];
        let number_density = [3.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let pressure = [100.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let d = RowData {
            pos: &pos,
            vel: &vel,
            code: &code,
            dirichlet: &dirichlet,
            number_density: &number_density,
            pressure: &pressure,
            head: None,
        };
        let c = RowConstants {
            lap_factor: 2.0,
            re_lap: 17.0 / 7.0,
            d_over_n0: 0.5,
            n0: 4.0,
            kc: 10.0,
            gamma: 0.5,
            rho: 2.0,
            dt: 0.1,
            filled_n0: None,
            lap_weight: LapWeight::Standard,
            source: SourceForm::Mixed,
        };
        // The divergence pairs, weights given: 2 (1 . 1) + 1 (2 . 1) + 1 (3 . -1) = 1, times D/n0 = 0.5.
        let near: (&[u32], &[f64]) = (&[1, 2, 3], &[2.0, 1.0, 1.0]);
        let mut row = Vec::new();
        let mut lap = NearPairs::default();
        lap.gather(&pos, &pos[0], &[1, 2, 3, 4, 5], c.re_lap);
        let rhs = build_row(&d, &c, 0, near, (lap.j(), lap.w()), &mut row);
        // a = 2 W: 2 for the unknown at 1, 2 for the Dirichlet at 1, 6/17 for the unknown at 2; the
        // Neumann neighbour and the one beyond the radius take no part.
        let want = [
            (3, -6.0 / 17.0),
            (5, 10.0 + 2.0 + 2.0 + 6.0 / 17.0),
            (7, -2.0),
        ];
        assert_eq!(row.len(), want.len(), "{row:?}");
        for (&(col, v), &(wcol, wv)) in row.iter().zip(&want) {
            assert_eq!(col, wcol, "{row:?}");
            assert!(
                (v - wv).abs() < 1e-12 * wv.abs(),
                "column {col}: {v} vs {wv}"
            );
        }
        // b = (1 - 0.5) 2/0.1 0.5 - 0.5 2/0.01 (3 - 4)/4 = 5 + 25; rhs = -b + kc P^n + a P_Dirichlet
        // = -30 + 1000 + 100.
        assert!((rhs - 1070.0).abs() < 1e-12 * 1070.0, "rhs {rhs}");

        // With the hydrostatic wall condition the Neumann neighbour at (-1, 0), W(1) = 1, enters with
        // P_3 - P_0 = head_3 . (r_3 - r_0) = (7, 5) . (-1, 0) = -7: the rhs gains a (P_3 - P_0) = 2 (-7);
        // the matrix is unchanged.
        let mut head = [Vec3::zeros(); 6];
        head[3] = Vec3::new(7.0, 5.0, 0.0);
        let dh = RowData {
            head: Some(&head),
            ..d
        };
        let mut row_h = Vec::new();
        let rhs_h = build_row(&dh, &c, 0, near, (lap.j(), lap.w()), &mut row_h);
        assert_eq!(row_h, row);
        assert!(
            (rhs_h - (1070.0 - 14.0)).abs() < 1e-12 * 1070.0,
            "rhs {rhs_h}"
        );

        // With predicted walls the Neumann neighbour's velocity in the divergence becomes
        // (3, 0) + dt head / rho = (3.35, 0.25): its pair gives -3.35 for -3, the divergence
        // 0.5 (2 + 2 - 3.35) = 0.325, b = 0.5 2/0.1 0.325 + 25 = 28.25, and the rhs -28.25 + 1100 - 14.
        let mut vel_p = Vec::new();
        predicted_velocities(&vel, &code, &head, c.dt / c.rho, &mut vel_p);
        let dp = RowData { vel: &vel_p, ..dh };
        let mut row_p = Vec::new();
        let rhs_p = build_row(&dp, &c, 0, near, (lap.j(), lap.w()), &mut row_p);
        assert_eq!(row_p, row);
        assert!((rhs_p - 1057.75).abs() < 1e-12 * 1057.75, "rhs {rhs_p}");

        // A filled surface: the support holds W = 1 + 1 + 1 (the Neumann wall counts) + 3/17, so
        // against n0 = 5 the share 31/17 is missing, and the diagonal gains 2 (31/17) for neighbours
        // at P = 0; the rhs is unchanged. Without the Dirichlet neighbour, or with no share missing,
        // the row is the cut one.
        let filled = RowConstants {
            filled_n0: Some(5.0),
            ..c
        };
        let mut row_f = Vec::new();
        let rhs_f = build_row(&d, &filled, 0, near, (lap.j(), lap.w()), &mut row_f);
        let diag_f = row_f.iter().find(|e| e.0 == 5).map(|e| e.1);
        let want_f = 10.0 + 2.0 + 2.0 + 6.0 / 17.0 + 62.0 / 17.0;
        assert!(
            diag_f.is_some_and(|v| (v - want_f).abs() < 1e-12 * want_f),
            "{row_f:?}"
        );
        assert_eq!(rhs_f, rhs);
        let full = RowConstants {
            filled_n0: Some(3.0),
            ..c
        };
        build_row(&d, &full, 0, near, (lap.j(), lap.w()), &mut row_f);
        assert_eq!(row_f, row);
        let mut code_i = code;
        code_i[2] = 8;
        let di = RowData { code: &code_i, ..d };
        let mut row_i = Vec::new();
        build_row(&di, &c, 0, near, (lap.j(), lap.w()), &mut row_i);
        let mut row_if = Vec::new();
        build_row(&di, &filled, 0, near, (lap.j(), lap.w()), &mut row_if);
        assert_eq!(row_if, row_i);

        // A dry wall: the Neumann neighbour at (-1, 0), W = 1, taken as air. The diagonal gains its
        // a = 2 at P = 0, and the head's term is gone (the rhs of the rows without a head).
        let mut code_d = code;
        code_d[3] = DRY_WALL;
        let dd = RowData {
            code: &code_d,
            ..dh
        };
        let mut row_d = Vec::new();
        let rhs_d = build_row(&dd, &c, 0, near, (lap.j(), lap.w()), &mut row_d);
        let diag = |r: &[(PetscInt, f64)]| r.iter().find(|e| e.0 == 5).map_or(f64::NAN, |e| e.1);
        assert!((diag(&row_d) - diag(&row) - 2.0).abs() < 1e-12, "{row_d:?}");
        assert_eq!(row_d.len(), row.len());
        assert!((rhs_d - 1070.0).abs() < 1e-12 * 1070.0, "rhs {rhs_d}");
        // With a filled surface and no Dirichlet neighbour, the dry wall alone brings the air's
        // share: the support 3 + 3/17 misses 31/17 of n0 = 5, so the diagonal gains 2 + 62/17.
        code_i[3] = DRY_WALL;
        let did = RowData { code: &code_i, ..d };
        build_row(&did, &filled, 0, near, (lap.j(), lap.w()), &mut row_if);
        let gain = diag(&row_if) - diag(&row_i);
        assert!((gain - (2.0 + 62.0 / 17.0)).abs() < 1e-12, "gain {gain}");
    }

    /// On an interior particle of the ideal lattice both Laplacians give lap P of P = x^2 + 2 y^2 + 3
    /// z^2 (2 + 4 + 6; 2 + 4 in 2D) and both divergences div u of u = (x, 2y, 3z), since each is
    /// normalised on that lattice: round-off, 1e-9 relative. The neighbours are Dirichlet, so the row
    /// holds the Laplacian in its right-hand side: sum_j a_ij P_j - (sum_j a_ij) P_i with P_i = 0.
    #[test]
    fn higher_order_rows_are_exact_on_the_lattice() {
        use crate::mps::higher_order::HigherOrderLattice;
        use crate::mps::operators::LatticeConstants;
        let (l0, rho, dt) = (0.004, 1000.0, 1e-3);
        for dim in [2, 3] {
            let half = 5;
            let kz = if dim == 3 { half } else { 0 };
            let mut pos = vec![Vec3::zeros()];
            for k in -kz..=kz {
                for j in -half..=half {
                    for i in -half..=half {
                        if (i, j, k) != (0, 0, 0) {
                            pos.push(Vec3::new(i as f64, j as f64, k as f64) * l0);
                        }
                    }
                }
            }
            let n = pos.len();
            let mut code = vec![DIRICHLET; n];
            code[0] = 0;
            let dirichlet: Vec<f64> = pos
                .iter()
                .map(|r| r.x * r.x + 2.0 * r.y * r.y + 3.0 * r.z * r.z)
                .collect();
            let vel: Vec<Vec3> = pos
                .iter()
                .map(|r| Vec3::new(r.x, 2.0 * r.y, 3.0 * r.z))
                .collect();
            let lat = LatticeConstants::new(dim, l0, 3.1);
            let ho = HigherOrderLattice::new(dim, l0, 3.1);
            let number_density = vec![lat.n0; n];
            let zeros = vec![0.0; n];
            let d = RowData {
                pos: &pos,
                vel: &vel,
                code: &code,
                dirichlet: &dirichlet,
                number_density: &number_density,
                pressure: &zeros,
                head: None,
            };
            let mut near = NearPairs::default();
            let js: Vec<u32> = (1..n as u32).collect();
            near.gather(&pos, &pos[0], &js, lat.re);
            let pairs = (near.j(), near.w());
            let (lap_want, div_want) = if dim == 3 { (12.0, 6.0) } else { (6.0, 3.0) };
            let hl = LapWeight::HigherOrder { re: ho.re, dim };
            let hs = SourceForm::Hs {
                re: ho.re,
                factor: ho.source_factor,
            };
            for (lap_weight, lap_factor, source) in [
                (
                    LapWeight::Standard,
                    lat.laplacian_factor(dim),
                    SourceForm::Mixed,
                ),
                (hl, ho.laplacian_factor, hs),
            ] {
                let c = RowConstants {
                    lap_factor,
                    re_lap: lat.re,
                    d_over_n0: dim as f64 / lat.n0,
                    n0: lat.n0,
                    kc: 0.0,
                    gamma: 0.0,
                    rho,
                    dt,
                    filled_n0: None,
                    lap_weight,
                    source,
                };
                let mut row = Vec::new();
                let rhs = build_row(&d, &c, 0, pairs, pairs, &mut row);
                let zero_velocity = RowData {
                    vel: &vec![Vec3::zeros(); n],
                    ..d
                };
                let lap = build_row(&zero_velocity, &c, 0, pairs, pairs, &mut row);
                assert!(
                    (lap - lap_want).abs() < 1e-9 * lap_want,
                    "D={dim} {lap_weight:?}: lap {lap}"
                );
                let div = (lap - rhs) * dt / rho;
                assert!(
                    (div - div_want).abs() < 1e-9 * div_want,
                    "D={dim} {source:?}: div {div}"
                );
            }
        }
    }

    /// Water at rest on a resting floor: after the predictor every fluid particle has u* = dt g. With
    /// predicted walls the floor moves the same way in the divergence, so the row sees no inflow; the
    /// plain divergence reads the same state as fluid running into the floor.
    #[test]
    fn predicted_walls_count_the_weight_once() {
        let (l0, dt, rho, g) = (1.0, 0.01, 1000.0, 9.81);
        let mut pos = vec![Vec3::zeros()];
        let mut code = vec![0];
        for x in [-1.0, 0.0, 1.0] {
            pos.push(Vec3::new(x * l0, -l0, 0.0));
            code.push(NEUMANN);
            pos.push(Vec3::new(x * l0, l0, 0.0));
            code.push(1);
        }
        let n = pos.len();
        let vel: Vec<Vec3> = code
            .iter()
            .map(|&c| {
                if c == NEUMANN {
                    Vec3::zeros()
                } else {
                    Vec3::new(0.0, -g * dt, 0.0)
                }
            })
            .collect();
        let head: Vec<Vec3> = code
            .iter()
            .map(|&c| {
                if c == NEUMANN {
                    Vec3::new(0.0, -rho * g, 0.0)
                } else {
                    Vec3::zeros()
                }
            })
            .collect();
        let js: Vec<u32> = (1..n as u32).collect();
        let ws = vec![1.0; n - 1];
        let mut vel_p = Vec::new();
        predicted_velocities(&vel, &code, &head, dt / rho, &mut vel_p);
        let div = divergence(&pos, &vel_p, 0, &js, &ws, 1.0);
        assert!(div.abs() < 1e-12, "predicted walls: div {div}");
        let plain = divergence(&pos, &vel, 0, &js, &ws, 1.0);
        assert!(
            plain < -1e-3,
            "plain walls: div {plain} (fluid running into the floor)"
        );
    }

    #[test]
    fn ppe_roles_from_codes() {
        assert_eq!(PpeRole::of(0), PpeRole::Unknown(0));
        assert_eq!(PpeRole::of(41), PpeRole::Unknown(41));
        assert_eq!(PpeRole::of(DIRICHLET), PpeRole::Dirichlet);
        assert_eq!(PpeRole::of(NEUMANN), PpeRole::Neumann);
        assert!(!PpeRole::of(DIRICHLET).is_unknown());
    }

    /// More unknowns than a 32-bit index numbers is an error naming the count, not a wrapped index.
    #[test]
    fn ppe_numbering_beyond_i32_is_an_error() {
        assert_eq!(checked_first_row(7, 10).unwrap(), 7);
        let max = i32::MAX as u64;
        assert_eq!(checked_first_row(max - 1, max).unwrap(), i32::MAX - 1);
        let e = checked_first_row(5, max + 1).unwrap_err();
        assert!(
            matches!(e, StepError::TooManyUnknowns { count, .. } if count == max + 1),
            "{e:?}"
        );
        assert!(e.to_string().contains("2147483648"), "{e}");
        assert!(checked_first_row(max + 3, max + 10).is_err());
    }
}
