//! MPI check of the slab decomposition: run as `mpirun -np N domain_check`.
//!
//! Builds the same deterministic 2D particle set on every rank, then checks that distribute, migrate
//! and rebalance conserve the id set and put every particle on its owner, that the ghost layer holds
//! exactly the neighbours a global brute-force search finds, that ghost value updates and ghost
//! refreshes deliver the owners' values, and that errors are reported on every rank without hanging. Exits non-zero on any
//! failure.

use mpi::datatype::PartitionMut;
use mpi::traits::*;
use mpi::Count;
use mps_petsc::base::geometry::Vec3;
use mps_petsc::parallel::domain::Domain;
use mps_petsc::particles::{Kind, Particles};

const L0: f64 = 0.01;
const NX: i64 = 60;
const NY: i64 = 20;
const WALL_LAYERS: i64 = 3;
const HALO: f64 = 0.03;

/// Deterministic hash to [0, 1), the same on every rank.
fn unit(id: u64, salt: u64) -> f64 {
    let mut z = id
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(salt.wrapping_mul(0xBF58_476D_1CE4_E5B9));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

fn build() -> Particles {
    let mut p = Particles {
        dim: 2,
        l0: L0,
        ..Default::default()
    };
    let c = |i: i64| (i as f64 + 0.5) * L0;
    let mut id = 0u64;
    for j in 0..NY {
        for i in 0..NX {
            let d = Vec3::new(
                (unit(id, 1) - 0.5) * 0.4 * L0,
                (unit(id, 2) - 0.5) * 0.4 * L0,
                0.0,
            );
            let b = Vec3::new(c(i), c(j), 0.0) + d;
            p.push(b, b, Vec3::zeros(), Kind::Fluid, id);
            id += 1;
        }
    }
    for j in -WALL_LAYERS..NY + WALL_LAYERS {
        for i in -WALL_LAYERS..NX + WALL_LAYERS {
            let inside = (0..NX).contains(&i) && j >= 0;
            if inside {
                continue;
            }
            let b = Vec3::new(c(i), c(j), 0.0);
            p.push(b, b, Vec3::zeros(), Kind::Wall, id);
            id += 1;
        }
    }
    for (k, pr) in p.pressure.iter_mut().enumerate() {
        *pr = k as f64 * 0.5;
    }
    p.n_owned = p.len();
    p
}

fn gather<T: Equivalence + Default + Clone>(d: &Domain, local: &[T]) -> Vec<T> {
    let comm = d.comm();
    let n = local.len() as Count;
    let mut counts = vec![0 as Count; d.size()];
    comm.all_gather_into(&n, &mut counts[..]);
    let mut displs = Vec::with_capacity(counts.len());
    let mut acc = 0;
    for &c in &counts {
        displs.push(acc);
        acc += c;
    }
    let mut out = vec![T::default(); acc as usize];
    {
        let mut part = PartitionMut::new(&mut out[..], &counts[..], &displs[..]);
        comm.all_gather_varcount_into(local, &mut part);
    }
    out
}

struct Checker {
    rank: usize,
    failures: Vec<String>,
}

impl Checker {
    fn check(&mut self, ok: bool, what: impl FnOnce() -> String) {
        if !ok {
            let m = what();
            eprintln!("rank {}: FAIL: {}", self.rank, m);
            self.failures.push(m);
        }
    }
}

/// Ids conserved globally, every owned particle on its owner, no ghosts left.
fn check_ownership(d: &Domain, p: &Particles, n_total: usize, stage: &str, c: &mut Checker) {
    c.check(p.n_owned == p.len(), || {
        format!("{stage}: n_owned {} != len {}", p.n_owned, p.len())
    });
    let misplaced = (0..p.n_owned)
        .filter(|&i| d.owner_of(p.body[i].x) != d.rank())
        .count();
    c.check(misplaced == 0, || {
        format!("{stage}: {misplaced} owned particles outside my slab")
    });
    let mut ids = gather(d, &p.id[..p.n_owned]);
    ids.sort_unstable();
    let expected: Vec<u64> = (0..n_total as u64).collect();
    c.check(ids == expected, || {
        format!(
            "{stage}: global id set wrong ({} ids gathered, {} expected)",
            ids.len(),
            n_total
        )
    });
}

/// Ghost layer vs a global brute-force search, and ghost value updates.
fn check_ghosts(d: &mut Domain, p: &mut Particles, stage: &str, c: &mut Checker) {
    if let Err(e) = d.build_ghosts(p, HALO) {
        c.check(false, || format!("{stage}: build_ghosts failed: {e}"));
        return;
    }
    let n = p.n_owned;
    let flat: Vec<f64> = p.pos[..n].iter().flat_map(|v| [v.x, v.y, v.z]).collect();
    let all_pos = gather(d, &flat);
    let all_id = gather(d, &p.id[..n]);
    let mut bad = 0usize;
    for i in 0..n {
        let mut local: Vec<u64> = (0..p.len())
            .filter(|&j| j != i && (p.pos[j] - p.pos[i]).norm() <= HALO)
            .map(|j| p.id[j])
            .collect();
        local.sort_unstable();
        let mut global: Vec<u64> = (0..all_id.len())
            .filter(|&j| {
                let q = Vec3::new(all_pos[3 * j], all_pos[3 * j + 1], all_pos[3 * j + 2]);
                all_id[j] != p.id[i] && (q - p.pos[i]).norm() <= HALO
            })
            .map(|j| all_id[j])
            .collect();
        global.sort_unstable();
        if local != global {
            if bad < 3 {
                eprintln!(
                    "rank {}: {stage}: particle {} local neighbours {:?} != global {:?}",
                    d.rank(),
                    p.id[i],
                    local,
                    global
                );
            }
            bad += 1;
        }
    }
    c.check(bad == 0, || {
        format!("{stage}: {bad} owned particles have a wrong neighbour set")
    });
    // Ghost copies carry all fields: the pressure set at build time is k/2 of the original index.
    let mut dup = p.id.clone();
    dup.sort_unstable();
    dup.dedup();
    c.check(dup.len() == p.len(), || {
        format!("{stage}: a ghost duplicates a particle")
    });
    c.check(d.n_ghosts() == p.len() - n, || {
        format!("{stage}: n_ghosts mismatch")
    });
    let fields_ok = (n..p.len()).all(|i| {
        p.pressure[i] == p.id[i] as f64 * 0.5
            && (p.kind[i] == Kind::Fluid) == (p.id[i] < (NX * NY) as u64)
            && p.body[i] == p.pos[i]
    });
    c.check(fields_ok, || {
        format!("{stage}: ghost pressure/kind/body not copied from the owner")
    });

    let mut f: Vec<f64> = (0..p.len())
        .map(|i| if i < n { p.id[i] as f64 } else { f64::NAN })
        .collect();
    match d.update_ghosts_f64(&mut f, n) {
        Ok(()) => {
            let wrong = (n..p.len()).filter(|&i| f[i] != p.id[i] as f64).count();
            c.check(wrong == 0, || {
                format!("{stage}: {wrong} f64 ghost values differ from the id")
            });
        }
        Err(e) => c.check(false, || format!("{stage}: update_ghosts_f64: {e}")),
    }
    let mut v: Vec<Vec3> = (0..p.len())
        .map(|i| if i < n { p.pos[i] * 2.0 } else { Vec3::zeros() })
        .collect();
    match d.update_ghosts_vec3(&mut v, n) {
        Ok(()) => {
            let wrong = (n..p.len()).filter(|&i| v[i] != p.pos[i] * 2.0).count();
            c.check(wrong == 0, || {
                format!("{stage}: {wrong} vec3 ghost values wrong")
            });
        }
        Err(e) => c.check(false, || format!("{stage}: update_ghosts_vec3: {e}")),
    }
    let mut k: Vec<i32> = (0..p.len())
        .map(|i| if i < n { -(p.id[i] as i32) } else { 1 })
        .collect();
    match d.update_ghosts_i32(&mut k, n) {
        Ok(()) => {
            let wrong = (n..p.len()).filter(|&i| k[i] != -(p.id[i] as i32)).count();
            c.check(wrong == 0, || {
                format!("{stage}: {wrong} i32 ghost values wrong")
            });
        }
        Err(e) => c.check(false, || format!("{stage}: update_ghosts_i32: {e}")),
    }
    // A field of the wrong length must fail (here on every rank with neighbours, without hanging).
    let mut short = vec![0.0f64; n];
    let r = d.update_ghosts_f64(&mut short, n);
    if p.len() > n {
        c.check(r.is_err(), || {
            format!("{stage}: a too-short field was accepted")
        });
    }

    // A refresh of the same ghost set brings every ghost's position, velocity, body position and
    // pressure to its owner's new values (on a copy, so `p` keeps the values checked above).
    let mut q = p.clone();
    let moved = |id: u64| Vec3::new(unit(id, 11), unit(id, 12), 0.0) * (0.1 * L0);
    for i in 0..n {
        q.pos[i] += moved(q.id[i]);
        q.body[i] = q.pos[i] - Vec3::new(0.0, L0, 0.0);
        q.vel[i] = moved(q.id[i]) * 3.0;
        q.pressure[i] = q.id[i] as f64 * 3.0;
    }
    match d.refresh_ghosts(&mut q) {
        Ok(()) => {
            let wrong = (n..q.len())
                .filter(|&i| {
                    let id = q.id[i];
                    q.pos[i] != p.pos[i] + moved(id)
                        || q.body[i] != q.pos[i] - Vec3::new(0.0, L0, 0.0)
                        || q.vel[i] != moved(id) * 3.0
                        || q.pressure[i] != id as f64 * 3.0
                        || q.kind[i] != p.kind[i]
                })
                .count();
            c.check(wrong == 0, || {
                format!("{stage}: {wrong} refreshed ghosts differ from their owners")
            });
        }
        Err(e) => c.check(false, || format!("{stage}: refresh_ghosts: {e}")),
    }
    // Without its ghosts the particle set no longer matches the ghost set: every rank fails if any
    // rank had ghosts.
    q.truncate_ghosts();
    let r = d.refresh_ghosts(&mut q);
    let had_ghosts = d.any(p.len() > n);
    c.check(r.is_err() == had_ghosts, || {
        format!("{stage}: refresh_ghosts of a particle set without its ghosts gave {r:?}")
    });
}

fn weights(p: &Particles) -> Vec<f64> {
    p.kind[..p.n_owned]
        .iter()
        .map(|k| if *k == Kind::Fluid { 1.0 } else { 0.5 })
        .collect()
}

fn run(world: mpi::topology::SimpleCommunicator) -> Vec<String> {
    let mut d = Domain::new(world, 0.0, NX as f64 * L0);
    let np = d.size();
    let mut c = Checker {
        rank: d.rank(),
        failures: Vec::new(),
    };
    let full = build();
    let n_total = full.len();

    // Distribute.
    let mut p = full.clone();
    d.distribute(&mut p);
    check_ownership(&d, &p, n_total, "distribute", &mut c);
    // Field values travel with the particles: pressure was set to half the original index = id / 2.
    let pr_ok = (0..p.n_owned).all(|i| p.pressure[i] == p.id[i] as f64 * 0.5);
    c.check(pr_ok, || "distribute: pressure does not match id".into());

    // Move fluid by random displacements < l0 and migrate.
    for i in 0..p.n_owned {
        if p.kind[i] == Kind::Fluid {
            let a = unit(p.id[i], 7) * std::f64::consts::TAU;
            let r = 0.999 * L0 * unit(p.id[i], 8);
            let dv = Vec3::new(r * a.cos(), r * a.sin(), 0.0);
            p.body[i] += dv;
            p.pos[i] = p.body[i];
            p.vel[i] = dv;
        }
    }
    if let Err(e) = d.migrate(&mut p) {
        c.check(false, || format!("migrate after move: {e}"));
    }
    check_ownership(&d, &p, n_total, "migrate after move", &mut c);
    let fields_ok = (0..p.n_owned).all(|i| {
        p.pressure[i] == p.id[i] as f64 * 0.5
            && (p.kind[i] == Kind::Fluid) == (p.id[i] < (NX * NY) as u64)
    });
    c.check(fields_ok, || {
        "migrate after move: fields not carried".into()
    });
    check_ghosts(&mut d, &mut p, "ghosts after move", &mut c);

    // Deliberately imbalanced: rank 0 owns 90 % of the tank length.
    if np > 1 {
        let len = NX as f64 * L0;
        let mut b = vec![0.0, 0.9 * len];
        for k in 1..np {
            b.push(0.9 * len + 0.1 * len * k as f64 / (np - 1) as f64);
        }
        if let Err(e) = d.set_bounds(&b) {
            c.check(false, || format!("set_bounds: {e}"));
        }
        if let Err(e) = d.migrate(&mut p) {
            c.check(false, || format!("migrate to imbalanced bounds: {e}"));
        }
        check_ownership(&d, &p, n_total, "imbalanced start", &mut c);
    }
    let w = weights(&p);
    let before = d.rebalance(&p, &w);
    if let Err(e) = d.migrate(&mut p) {
        c.check(false, || format!("migrate after rebalance: {e}"));
    }
    check_ownership(&d, &p, n_total, "rebalance", &mut c);
    let after = d.imbalance(weights(&p).iter().sum());
    if d.rank() == 0 {
        println!(
            "imbalance before {before:.3}, after {after:.3}, bounds {:?}",
            d.bounds()
        );
    }
    if np > 1 {
        c.check(before > 1.5, || {
            format!("imbalanced start measured only {before}")
        });
    }
    c.check(after <= 1.1, || {
        format!("imbalance after rebalance {after} > 1.1")
    });
    check_ghosts(&mut d, &mut p, "ghosts after rebalance", &mut c);

    // Collective helpers.
    let me = d.rank() as u64;
    c.check(d.sum_u64(me + 1) == (np * (np + 1) / 2) as u64, || {
        "sum_u64".into()
    });
    c.check(d.exclusive_scan_u64(me + 1) == me * (me + 1) / 2, || {
        "exclusive_scan_u64".into()
    });
    c.check(d.max_f64(me as f64) == (np - 1) as f64, || "max_f64".into());
    c.check(d.min_f64(me as f64) == 0.0, || "min_f64".into());
    c.check(d.sum_f64(1.5) == 1.5 * np as f64, || "sum_f64".into());
    let mut pose = if d.rank() == 0 {
        [0.1, 0.2, 0.3]
    } else {
        [0.0; 3]
    };
    d.broadcast_f64s(0, &mut pose);
    c.check(pose == [0.1, 0.2, 0.3], || "broadcast_f64s".into());
    c.check(d.any(d.rank() + 1 == np) && !d.any(false), || "any".into());

    // Errors are agreed: a halo wider than an interior slab fails on every rank (np >= 3 only).
    let wide = 0.5 * NX as f64 * L0;
    let mut q = p.clone();
    let r = d.build_ghosts(&mut q, wide);
    let interior_thin = (1..np.saturating_sub(1)).any(|s| d.bounds()[s + 1] - d.bounds()[s] < wide);
    c.check(r.is_err() == interior_thin, || {
        format!("build_ghosts with a {wide} m halo: expected error = {interior_thin}, got {r:?}")
    });
    if let Err(e) = &r {
        if d.rank() == 0 {
            println!("expected error: {e}");
        }
    }
    // A non-finite position on the last rank fails migrate on every rank.
    let mut q = p.clone();
    if d.rank() + 1 == np && q.n_owned > 0 {
        q.body[0].x = f64::NAN;
    }
    let r = d.migrate(&mut q);
    c.check(r.is_err(), || {
        "migrate with a NaN body x did not fail here".into()
    });
    if let Err(e) = &r {
        if d.rank() == 0 {
            println!("expected error: {e}");
        }
    }

    c.failures
}

fn main() {
    let Some(universe) = mpi::initialize() else {
        eprintln!("domain_check: MPI initialisation failed");
        std::process::exit(2);
    };
    let world = universe.world();
    let rank = world.rank();
    let np = world.size();
    let failures = run(world.duplicate());
    let mut any = 0i32;
    world.all_reduce_into(
        &(failures.len() as i32),
        &mut any,
        mpi::collective::SystemOperation::sum(),
    );
    if rank == 0 {
        if any == 0 {
            println!("domain_check OK np={np}");
        } else {
            println!("domain_check FAILED np={np}: {any} failures");
        }
    }
    drop(world);
    drop(universe);
    std::process::exit(if any == 0 { 0 } else { 1 });
}
