//! MPI check of the operators on a distributed lattice: run as `mpirun -np N operators_check`.
//!
//! Every rank builds the whole lattice of a case (the TC9 tank in 2D and 3D), perturbs the fluid
//! positions and sets smooth nonlinear fields, and evaluates number density, gradient (the default
//! model), Laplacian and divergence (`mps_petsc::mps::operators` and `surface`, the functions the step
//! calls) on every particle:
//! that is what one rank computes. Then it keeps its slab, builds the ghost layer of width
//! re_max + skin, evaluates the same operators on its owned particles with the ghosts as neighbours, and
//! compares by id. A missing or stale ghost changes a sum by a whole kernel term (relative 1e-2 or more),
//! while the summation order alone changes it by round-off, so the bound is 1e-12 of each operator's
//! scale. The fields are then changed, only the ghost values are refreshed (`update_ghosts_*`, as the
//! step does between its phases), and the check is repeated; and again after a rebalance with uneven
//! cuts. Exits non-zero on any failure.

use mpi::traits::*;
use mps_petsc::base::geometry::{Pose, Vec3};
use mps_petsc::config::case::{Case, GradientModel};
use mps_petsc::mps::gradient::gradient;
use mps_petsc::mps::neighbors::{NeighborList, WeightedList};
use mps_petsc::mps::operators::{divergence, kernel, laplacian_sum, LatticeConstants, NearPairs};
use mps_petsc::mps::surface::density_and_asymmetry;
use mps_petsc::parallel::domain::Domain;
use mps_petsc::particles::{build_lattice, Kind, Particles};

const TOL: f64 = 1e-12;

/// Deterministic hash to [0, 1).
fn unit(id: u64, salt: u64) -> f64 {
    let mut z = id
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(salt.wrapping_mul(0xBF58_476D_1CE4_E5B9));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth nonlinear scalar field; `phase` changes it between the passes.
fn scalar(r: &Vec3, phase: f64) -> f64 {
    1e3 * ((7.0 * r.x + phase).sin() * (5.0 * r.y).cos() + 3.0 * r.z * r.x + r.y * r.y)
}

fn vector(r: &Vec3, phase: f64) -> Vec3 {
    Vec3::new(
        (4.0 * r.y + phase).sin() + r.x * r.x,
        (3.0 * r.x).cos() * r.y,
        (2.0 * r.z + r.x).sin(),
    )
}

struct Eval {
    n: Vec<f64>,
    grad: Vec<Vec3>,
    lap: Vec<Vec3>,
    div: Vec<f64>,
}

/// The operators on particles 0..count, with every local particle (owned and ghosts) as a neighbour.
fn evaluate(
    p: &Particles,
    f: &[f64],
    u: &[Vec3],
    count: usize,
    nd: &LatticeConstants,
    lc: &LatticeConstants,
    skin: f64,
) -> Eval {
    let dim = p.dim;
    let mut nl = NeighborList::default();
    nl.build(
        &p.pos,
        |_| true,
        |i| i < count,
        nd.re.max(lc.re) + skin,
        dim,
    );
    // The step's pairs within the number-density radius, with their weights.
    let mut near = WeightedList::default();
    near.filter(&nl, &p.pos, nd.re, |r| kernel(r, nd.re));
    let d_over_n0 = dim as f64 / nd.n0;
    let mut e = Eval {
        n: Vec::with_capacity(count),
        grad: Vec::with_capacity(count),
        lap: Vec::with_capacity(count),
        div: Vec::with_capacity(count),
    };
    let mut pairs = NearPairs::default();
    for i in 0..count {
        let (js, ws) = near.of(i);
        pairs.gather(&p.pos, &p.pos[i], nl.of(i), nd.re);
        e.n.push(density_and_asymmetry(&p.pos, i, &mut pairs, d_over_n0).0);
        let model = GradientModel::Koshizuka;
        e.grad
            .push(gradient(&p.pos, f, i, js, ws, model, d_over_n0));
        let lap =
            laplacian_sum(&p.pos, u, i, nl.of(i), lc.re, &mut pairs) * lc.laplacian_factor(dim);
        e.lap.push(lap);
        e.div.push(divergence(&p.pos, u, i, js, ws, d_over_n0));
    }
    e
}

struct Tally {
    rank: usize,
    failures: usize,
}

impl Tally {
    fn fail(&mut self, m: String) {
        eprintln!("rank {}: FAIL: {m}", self.rank);
        self.failures += 1;
    }
}

/// Max relative difference per operator over my owned particles, and over those within `near` of a cut.
#[allow(clippy::too_many_arguments)]
fn compare(
    d: &Domain,
    p: &Particles,
    dist: &Eval,
    serial: &Eval,
    index_of_id: &[usize],
    near: f64,
    label: &str,
    t: &mut Tally,
) {
    let scale =
        |v: &mut dyn Iterator<Item = f64>| d.max_f64(v.fold(0.0, |a: f64, x| a.max(x.abs())));
    let s_n = scale(&mut serial.n.iter().copied());
    let s_g = scale(&mut serial.grad.iter().map(|g| g.norm()));
    let s_l = scale(&mut serial.lap.iter().map(|l| l.norm()));
    let s_d = scale(&mut serial.div.iter().copied());
    let cuts = &d.bounds()[1..d.size()];
    let mut worst = [0.0f64; 4];
    let mut worst_cut = [0.0f64; 4];
    let mut n_cut = 0u64;
    for i in 0..p.n_owned {
        let k = index_of_id[p.id[i] as usize];
        let diff = [
            (dist.n[i] - serial.n[k]).abs() / s_n,
            (dist.grad[i] - serial.grad[k]).norm() / s_g,
            (dist.lap[i] - serial.lap[k]).norm() / s_l,
            (dist.div[i] - serial.div[k]).abs() / s_d,
        ];
        let at_cut = cuts.iter().any(|c| (p.body[i].x - c).abs() < near);
        if at_cut {
            n_cut += 1;
        }
        for a in 0..4 {
            worst[a] = worst[a].max(diff[a]);
            if at_cut {
                worst_cut[a] = worst_cut[a].max(diff[a]);
            }
        }
    }
    let worst: Vec<f64> = worst.iter().map(|&w| d.max_f64(w)).collect();
    let worst_cut: Vec<f64> = worst_cut.iter().map(|&w| d.max_f64(w)).collect();
    let n_cut = d.sum_u64(n_cut);
    if d.rank() == 0 {
        println!(
            "{label}: np={} max relative difference n {:.2e} grad {:.2e} lap {:.2e} div {:.2e}; at the cuts ({n_cut} particles within re_max) {:.2e} {:.2e} {:.2e} {:.2e}",
            d.size(),
            worst[0], worst[1], worst[2], worst[3],
            worst_cut[0], worst_cut[1], worst_cut[2], worst_cut[3]
        );
    }
    let names = ["number density", "gradient", "Laplacian", "divergence"];
    for a in 0..4 {
        if worst[a] > TOL || worst[a].is_nan() {
            t.fail(format!(
                "{label}: {} differs by {:.3e} (bound {TOL:e})",
                names[a], worst[a]
            ));
        }
    }
    if d.size() > 1 && n_cut == 0 {
        t.fail(format!(
            "{label}: no particle near a slab cut: the check would not test the halo"
        ));
    }
}

fn check_case(world: &mpi::topology::SimpleCommunicator, case_file: &str, l0: f64, t: &mut Tally) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(case_file);
    let case = match Case::load(&path, &[format!("numerics.l0={l0}")]) {
        Ok(c) => c,
        Err(e) => {
            t.fail(format!("{case_file}: {e}"));
            return;
        }
    };
    let dim = case.dimension();
    let center = Vec3::new(0.5 * case.tank.length, case.tank.axis_height, 0.0);
    // A heeled tank: world and body frames differ, as in a rolling run.
    let pose = Pose::new(0.1, 0.0, center);
    let (mut full, _) = build_lattice(&case, &pose);
    // Perturb the fluid off the lattice (up to 0.2 l0), so no distance is exactly re or symmetric.
    for i in 0..full.len() {
        if full.kind[i] == Kind::Fluid {
            let id = full.id[i];
            let z = if dim == 3 { unit(id, 3) - 0.5 } else { 0.0 };
            let db = Vec3::new(unit(id, 1) - 0.5, unit(id, 2) - 0.5, z) * (0.4 * l0);
            full.body[i] += db;
            full.pos[i] = pose.to_world(&full.body[i]);
        }
    }
    full.n_owned = full.len();
    let n_total = full.len();
    let max_id = full.id.iter().copied().max().unwrap_or(0) as usize;
    let mut index_of_id = vec![usize::MAX; max_id + 1];
    for (k, &id) in full.id.iter().enumerate() {
        index_of_id[id as usize] = k;
    }
    let nd = LatticeConstants::new(dim, l0, case.numerics.re_number_density);
    let lc = LatticeConstants::new(dim, l0, case.numerics.re_laplacian);
    let skin = 0.2 * l0;
    let width = nd.re.max(lc.re) + 2.0 * skin;

    let mut d = Domain::new(world.duplicate(), -8.0 * l0, case.tank.length + 8.0 * l0);
    let mut p = full.clone();
    d.distribute(&mut p);
    if d.sum_u64(p.n_owned as u64) != n_total as u64 {
        t.fail(format!("{case_file}: distribute lost particles"));
        return;
    }

    for (pass, phase) in [(0, 0.0), (1, 0.7), (2, 1.9)] {
        let fs: Vec<f64> = full.pos.iter().map(|r| scalar(r, phase)).collect();
        let us: Vec<Vec3> = full.pos.iter().map(|r| vector(r, phase)).collect();
        let serial = evaluate(&full, &fs, &us, n_total, &nd, &lc, skin);
        match pass {
            0 => {}
            1 => {
                // Fields change, the particles do not: refresh the ghost values only.
            }
            _ => {
                // Uneven weights (fluid only, and only the left third) move the cuts; then migrate.
                let w: Vec<f64> = (0..p.n_owned)
                    .map(|i| {
                        f64::from(p.kind[i] == Kind::Fluid && p.body[i].x < case.tank.length / 3.0)
                    })
                    .collect();
                d.rebalance_min_width(&p, &w, width);
                if let Err(e) = d.migrate(&mut p) {
                    t.fail(format!("{case_file}: migrate after rebalance: {e}"));
                    return;
                }
            }
        }
        if pass != 1 {
            if let Err(e) = d.build_ghosts(&mut p, width) {
                t.fail(format!("{case_file}: build_ghosts: {e}"));
                return;
            }
        }
        let n_owned = p.n_owned;
        let mut f: Vec<f64> = (0..p.len())
            .map(|i| {
                if i < n_owned {
                    scalar(&p.pos[i], phase)
                } else {
                    f64::NAN
                }
            })
            .collect();
        let mut u: Vec<Vec3> = (0..p.len())
            .map(|i| {
                if i < n_owned {
                    vector(&p.pos[i], phase)
                } else {
                    Vec3::repeat(f64::NAN)
                }
            })
            .collect();
        let r1 = d.update_ghosts_f64(&mut f, n_owned);
        let r2 = d.update_ghosts_vec3(&mut u, n_owned);
        if let Some(e) = r1.err().or(r2.err()) {
            t.fail(format!("{case_file}: update_ghosts: {e}"));
            return;
        }
        let dist = evaluate(&p, &f, &u, n_owned, &nd, &lc, skin);
        let label = format!(
            "{dim}D {case_file} l0={l0} pass {pass} ({}), {} ghosts on rank {}",
            [
                "fresh ghosts",
                "ghost values refreshed",
                "after rebalance + migrate"
            ][pass],
            d.n_ghosts(),
            d.rank()
        );
        compare(
            &d,
            &p,
            &dist,
            &serial,
            &index_of_id,
            nd.re.max(lc.re),
            &label,
            t,
        );
    }

    // Negative control: a halo of half the radius must show up as a large difference at the cuts,
    // or the comparison above could not have failed.
    if d.size() > 1 {
        let phase = 1.9;
        let fs: Vec<f64> = full.pos.iter().map(|r| scalar(r, phase)).collect();
        let us: Vec<Vec3> = full.pos.iter().map(|r| vector(r, phase)).collect();
        let serial = evaluate(&full, &fs, &us, n_total, &nd, &lc, skin);
        if let Err(e) = d.build_ghosts(&mut p, 0.5 * nd.re.max(lc.re)) {
            t.fail(format!("{case_file}: build_ghosts (narrow): {e}"));
            return;
        }
        let f: Vec<f64> = p.pos.iter().map(|r| scalar(r, phase)).collect();
        let u: Vec<Vec3> = p.pos.iter().map(|r| vector(r, phase)).collect();
        let dist = evaluate(&p, &f, &u, p.n_owned, &nd, &lc, skin);
        let mut worst: f64 = 0.0;
        for i in 0..p.n_owned {
            let k = index_of_id[p.id[i] as usize];
            worst = worst.max((dist.n[i] - serial.n[k]).abs() / serial.n[k].abs().max(1e-300));
        }
        let worst = d.max_f64(worst);
        if d.rank() == 0 {
            println!("{dim}D negative control: halo of re_max/2 gives a number-density difference of {worst:.2e}");
        }
        if worst <= 1e-3 || worst.is_nan() {
            t.fail(format!(
                "{case_file}: a halo of half the radius was not detected ({worst:.3e})"
            ));
        }
    }
}

fn main() {
    let Some(universe) = mpi::initialize() else {
        eprintln!("operators_check: MPI initialisation failed");
        std::process::exit(2);
    };
    let world = universe.world();
    let rank = world.rank() as usize;
    let np = world.size();
    let mut t = Tally { rank, failures: 0 };
    check_case(&world, "cases/antiroll_2d.toml", 0.008, &mut t);
    check_case(&world, "cases/antiroll.toml", 0.0124, &mut t);
    let mut any = 0i32;
    world.all_reduce_into(
        &(t.failures as i32),
        &mut any,
        mpi::collective::SystemOperation::sum(),
    );
    if rank == 0 {
        if any == 0 {
            println!("operators_check OK np={np}");
        } else {
            println!("operators_check FAILED np={np}: {any} failures");
        }
    }
    drop(world);
    drop(universe);
    std::process::exit(if any == 0 { 0 } else { 1 });
}
