//! Neighbour lists kept over steps with a Verlet skin (`numerics.list_rebuild = "skin"`), on the 2D dam
//! break (the fastest flow of the shipped cases, so the lists are rebuilt often and kept often): the run
//! equals one that rebuilds every step, bit for bit on one rank and to round-off on two, and the lists
//! are kept exactly while no fluid particle can have moved half the skin.
mod common;

use mps_petsc::io::read_snapshot;
use mps_petsc::post::analysis::Series;
use std::collections::HashMap;
use std::path::Path;

const CASE: &str = "cases/dam_break_2d.toml";
/// The case's l0 and the skin of the lists, 0.2 l0 (crate::mps::step::FluidParams).
const L0: f64 = 0.0028575;
const HALF_SKIN: f64 = 0.5 * 0.2 * L0;
const GRAVITY: f64 = 9.81;

/// Series columns that are wall-clock timings, or that say when the lists were built.
const NOT_COMPARED: [&str; 7] = [
    "wall_time",
    "t_neighbors",
    "t_assembly",
    "t_amg_setup",
    "t_solve",
    "t_halo",
    "rebuilt_lists",
];
/// Columns of the slab bookkeeping: with kept lists a particle that crossed a cut stays with its rank
/// until the next rebuild, so these follow a different history by design.
const OWNERSHIP: [&str; 4] = ["imbalance", "rebalances", "migrated", "ghost_ratio"];

fn run(np: usize, out: &Path, steps: usize, extra: &[&str]) -> Series {
    let steps = steps.to_string();
    let mut args = vec![
        "run",
        CASE,
        "-q",
        "--out",
        out.to_str().unwrap(),
        "--max-steps",
        &steps,
    ];
    args.extend_from_slice(extra);
    let o = common::run(np, &args, 600);
    assert!(o.status.success(), "{args:?}\n{}", common::text(&o));
    Series::read_csv(&out.join("series.csv")).expect("series")
}

fn no_snapshots(mode: &str) -> Vec<String> {
    vec![
        "--set".into(),
        "output.snapshot_interval=0".into(),
        "--set".into(),
        format!("numerics.list_rebuild=\"{mode}\""),
    ]
}

/// Kept lists give the same run as lists rebuilt every step. On one rank every operator sums over the
/// pairs within its radius in the order of the neighbours' ids whenever the list was built, so the
/// series must be identical to the last bit. On two ranks a particle that crossed the slab cut stays with
/// its rank until the next rebuild, which moves its PPE row between the ranks and changes the solver's
/// round-off only: 1e-10 of each column's scale (1e-13 is seen over 300 steps), where one pair missing
/// from a list would change the number density of two particles by some 1e-2 n0.
#[test]
fn kept_lists_match_lists_rebuilt_every_step() {
    for np in [0usize, 2] {
        let runs: Vec<Series> = ["skin", "every_step"]
            .iter()
            .map(|mode| {
                let extra = no_snapshots(mode);
                let extra: Vec<&str> = extra.iter().map(String::as_str).collect();
                run(
                    np,
                    &common::scratch(&format!("verlet_{mode}_{np}")),
                    300,
                    &extra,
                )
            })
            .collect();
        let (kept, every) = (&runs[0], &runs[1]);
        let rebuilt: f64 = kept.column("rebuilt_lists").unwrap().iter().sum();
        assert!(
            every
                .column("rebuilt_lists")
                .unwrap()
                .iter()
                .all(|&r| r == 1.0),
            "every_step must rebuild on every step"
        );
        assert!(
            rebuilt > 1.0 && rebuilt < 150.0,
            "np {np}: the kept lists were rebuilt on {rebuilt} of 300 steps"
        );
        for name in &kept.columns {
            if NOT_COMPARED.contains(&name.as_str())
                || (np > 0 && OWNERSHIP.contains(&name.as_str()))
            {
                continue;
            }
            let (a, b) = (kept.column(name).unwrap(), every.column(name).unwrap());
            assert_eq!(a.len(), b.len());
            let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (k, (x, y)) in a.iter().zip(b).enumerate() {
                if np == 0 {
                    assert_eq!(
                        x.to_bits(),
                        y.to_bits(),
                        "np 1, {name}, row {k}: {x} against {y}"
                    );
                } else {
                    assert!(
                        (x - y).abs() <= 1e-10 * scale,
                        "np 2, {name}, row {k}: {x} against {y} (scale {scale})"
                    );
                }
            }
        }
    }
}

/// Fluid positions and velocities by particle id.
type Fluid = HashMap<u64, ([f64; 3], [f64; 3])>;
/// A particle's displacement measure from its position, velocity and reference position.
type Measure<'a> = &'a dyn Fn(&[f64; 3], &[f64; 3], &[f64; 3]) -> f64;

/// A snapshot's time and fluid.
fn fluid_by_id(path: &Path) -> (f64, Fluid) {
    let s = read_snapshot(path).expect("snapshot");
    let vel = s.velocity.as_deref().expect("velocity");
    let mut m = HashMap::new();
    let d = s.dim;
    for (k, &id) in s.id.iter().enumerate() {
        if s.kind[k] == 0 {
            // dim components per particle.
            let v3 = |a: &[f64]| {
                let mut v = [0.0; 3];
                v[..d].copy_from_slice(&a[d * k..d * (k + 1)]);
                v
            };
            m.insert(id, (v3(&s.position), v3(vel)));
        }
    }
    (s.time_s, m)
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// With a snapshot after every step (the tank is fixed, so the body frame is the world frame): at the
/// start of every step that kept the lists, every fluid particle is within half the skin of where it was
/// when they were last built (else a pair could be missing: the displacement beyond half the skin must
/// have triggered a rebuild); and a step that rebuilt them after keeping them did so because some
/// particle was predicted beyond half the skin by r* (d_i + dt (|u_i| + dt g)), not earlier. A step whose
/// successor also rebuilt may have rebuilt mid-step at r* (which forces the next one), so it is not held
/// to the prediction.
#[test]
fn lists_are_rebuilt_once_a_particle_may_have_moved_half_the_skin() {
    let out = common::scratch("verlet_displacement");
    let series = run(0, &out, 150, &["--set", "output.snapshot_interval=1e-4"]);
    let mut snaps: Vec<(f64, Fluid)> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            let name = p.file_name()?.to_str()?.to_string();
            (name.starts_with("snapshot_") && name.ends_with(".h5")).then(|| fluid_by_id(&p))
        })
        .collect();
    snaps.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (t, dt, rebuilt) = (
        series.column("t").unwrap(),
        series.column("dt").unwrap(),
        series.column("rebuilt_lists").unwrap(),
    );
    let at_start = |r: usize| {
        let t0 = t[r] - dt[r];
        &snaps
            .iter()
            .find(|s| (s.0 - t0).abs() < 1e-9)
            .unwrap_or_else(|| panic!("no snapshot at t = {t0}"))
            .1
    };
    let mut reference: Option<&Fluid> = None;
    let (mut kept, mut predicted) = (0, 0);
    let mut closest_kept: f64 = 0.0;
    for r in 0..t.len() {
        let now = at_start(r);
        let moved = |f: Measure| {
            reference.map_or(f64::INFINITY, |reference| {
                now.iter()
                    .map(|(id, (x, v))| f(x, v, &reference[id].0))
                    .fold(0.0f64, f64::max)
            })
        };
        if rebuilt[r] == 0.0 {
            let d = moved(&|x, _, x0| dist(x, x0));
            assert!(d <= HALF_SKIN, "step row {r} kept the lists with a particle {d:.3e} m away (half the skin {HALF_SKIN:.3e} m)");
            closest_kept = closest_kept.max(d);
            kept += 1;
        } else {
            let next_rebuilt = rebuilt.get(r + 1).is_some_and(|&x| x == 1.0);
            if r > 0 && rebuilt[r - 1] == 0.0 && !next_rebuilt {
                let speed = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                let p = moved(&|x, v, x0| dist(x, x0) + dt[r] * (speed(v) + dt[r] * GRAVITY));
                assert!(
                    p > HALF_SKIN,
                    "step row {r} rebuilt with every particle predicted within {p:.3e} m"
                );
                predicted += 1;
            }
            reference = Some(now);
        }
    }
    assert!(
        kept > 50 && predicted > 5,
        "{kept} steps kept the lists, {predicted} rebuilt on the prediction"
    );
    // The lists are kept up to near the threshold, not rebuilt well before it.
    assert!(
        closest_kept > 0.5 * HALF_SKIN,
        "largest kept displacement {closest_kept:.3e} m"
    );
}
