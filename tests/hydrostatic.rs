//! Still water: the pressure of particles deeper than 3 l0 must match rho g (h - y) with an L2 relative
//! error of at most 2%, no particle may leave the tank, the fluid count is conserved, and the kinetic
//! energy stays below 1e-4 of the water's potential-energy scale M g h.
//!
//! Scope, stated honestly: from zero pressure (the cases set fluid.initial_pressure = "zero", so the
//! PPE alone builds the field), 0.1 s (500 steps at the paper's dt, a 4% bound: the start-up
//! transient) for the np = 1 / np = 2 comparison and 3D, then the 2% bound at 0.5 s in 2D and on the
//! 3D column averaged over 0.3-0.5 s. At the fixed step of these cases the velocity noise saturates
//! near 20 mm/s (docs/stability.md), so those tests guard the pressure field and the decomposition.
//! Long-time settling is checked on `cases/still_water_2d.toml`, the CFL step with the consistent
//! gradient, over 20 s.
mod common;

use mps_petsc::io::read_snapshot;
use mps_petsc::post::analysis::Series;

struct Outcome {
    l2: f64,
    /// Mean of P - rho g (h - y) over the particles deeper than 3 l0, in rho g l0.
    bias: f64,
    ids: Vec<u64>,
    pressure_by_id: Vec<(u64, f64)>,
}

/// One still-water run and the quantities checked on its last snapshot.
struct Run<'a> {
    name: &'a str,
    np: usize,
    case: &'a str,
    sets: &'a [&'a str],
    /// Particle spacing, m.
    l0: f64,
    /// Water level, m.
    level: f64,
    /// Particle mass, kg.
    mass_scale: f64,
    /// End time, s.
    end: f64,
    /// Kinetic-energy bound as a fraction of M g h.
    ke_bound: f64,
}

fn run_case(r: &Run) -> Outcome {
    let Run {
        name,
        np,
        case,
        sets,
        l0,
        level,
        mass_scale,
        end,
        ke_bound,
    } = *r;
    let dir = common::scratch(name);
    let end_set = format!("numerics.end_time={end}");
    let snap_set = format!("output.snapshot_interval={end}");
    let mut args = vec![
        "run",
        case,
        "-q",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        &end_set,
        "--set",
        &snap_set,
    ];
    for s in sets {
        args.push("--set");
        args.push(s);
    }
    let out = common::run(np, &args, 600);
    assert!(out.status.success(), "{}", common::text(&out));
    let snap = read_snapshot(&dir.join("snapshot_000001.h5")).expect("final snapshot");
    assert!((snap.time_s - end).abs() < 1e-9);
    let pressure = snap.pressure.as_deref().expect("pressure");
    let dim = snap.dim;
    let (rho, g) = (998.0, 9.81);
    let (mut num, mut den) = (0.0, 0.0);
    let (mut err_sum, mut deep) = (0.0, 0usize);
    let mut ids = Vec::new();
    let mut pressure_by_id = Vec::new();
    for (k, &pk) in pressure.iter().enumerate() {
        if snap.kind[k] != 0 {
            continue;
        }
        ids.push(snap.id[k]);
        pressure_by_id.push((snap.id[k], pk));
        let y = snap.position[k * dim + 1];
        if y < level - 3.0 * l0 {
            let exact = rho * g * (level - y);
            num += (pk - exact).powi(2);
            den += exact * exact;
            err_sum += pk - exact;
            deep += 1;
        }
    }
    ids.sort();
    pressure_by_id.sort_by_key(|x| x.0);
    let s = Series::read_csv(&dir.join("series.csv")).unwrap();
    let n_fluid = s.column("n_fluid").unwrap();
    assert!(
        n_fluid.iter().all(|&n| n == n_fluid[0]),
        "fluid count changed"
    );
    assert_eq!(n_fluid[0] as usize, ids.len());
    let ke = *s.column("kinetic_energy").unwrap().last().unwrap();
    let pe_scale = ids.len() as f64 * mass_scale * g * level;
    assert_energy_budget_closes(&s, pe_scale);
    println!("{name}: KE {ke:.3e} J against M g h = {pe_scale:.3e} J");
    assert!(ke < ke_bound * pe_scale, "kinetic energy {ke} J too large");
    Outcome {
        l2: (num / den).sqrt(),
        bias: err_sum / deep.max(1) as f64 / (rho * g * l0),
        ids,
        pressure_by_id,
    }
}

/// The step's energy changes by phase (`de_*`, and `dk_*` for E_k alone) add up to the change of E_k + E_p (E_k) between rows, to
/// rounding of the energy scale `scale` (J): no phase changes the energy outside its bracket.
fn assert_energy_budget_closes(s: &Series, scale: f64) {
    let col = |name: &str| s.column(name).unwrap();
    let (ke, pe) = (col("kinetic_energy"), col("potential_energy"));
    let phases = ["projection", "shift", "close", "guard"];
    let mechanical = phases.map(|p| col(&format!("de_{p}")));
    let kinetic = phases.map(|p| col(&format!("dk_{p}")));
    for k in 1..ke.len() {
        let change = ke[k] + pe[k] - ke[k - 1] - pe[k - 1];
        let budget: f64 = mechanical.iter().map(|c| c[k]).sum();
        assert!(
            (change - budget).abs() < 1e-9 * scale,
            "row {k}: E changes by {change:.6e} J, the phases by {budget:.6e} J"
        );
        let change = ke[k] - ke[k - 1];
        let budget: f64 = kinetic.iter().map(|c| c[k]).sum();
        assert!(
            (change - budget).abs() < 1e-9 * scale,
            "row {k}: E_k changes by {change:.6e} J, the phases by {budget:.6e} J"
        );
    }
}

#[test]
fn hydrostatic_2d_pressure_on_one_and_two_ranks() {
    let l0 = 0.004;
    let m = 998.0 * l0 * l0 * 0.062;
    let a = run_case(&Run {
        name: "hydro2d_np1",
        np: 0,
        case: "cases/hydrostatic_2d.toml",
        sets: &[],
        l0,
        level: 0.092,
        mass_scale: m,
        end: 0.1,
        ke_bound: 1e-4,
    });
    let b = run_case(&Run {
        name: "hydro2d_np2",
        np: 2,
        case: "cases/hydrostatic_2d.toml",
        sets: &[],
        l0,
        level: 0.092,
        mass_scale: m,
        end: 0.1,
        ke_bound: 1e-4,
    });
    println!(
        "2D hydrostatic L2 error: np=1 {:.4}, np=2 {:.4}",
        a.l2, b.l2
    );
    // From zero pressure the column first falls and rebounds: the L2 error is 24% at 0.02 s, 6.2% at
    // 0.06 s, then 2.2-3.4% over 0.1-0.3 s (docs/stability.md). Here 4% at 0.1 s; the settled 2% bound is
    // checked at 0.5 s by hydrostatic_2d_half_second. Above all, np = 1 and np = 2 must agree.
    assert!(a.l2 <= 0.04, "L2 error {} above 4%", a.l2);
    assert_eq!(a.ids, b.ids, "np=1 and np=2 hold different particle sets");
    // Same physics on both decompositions, to solver tolerance (rtol 1e-8) amplified over 500 steps.
    let worst = a
        .pressure_by_id
        .iter()
        .zip(&b.pressure_by_id)
        .map(|(x, y)| (x.1 - y.1).abs())
        .fold(0.0, f64::max);
    println!("max |P(np=1) - P(np=2)| = {worst:.3e} Pa");
    assert!(worst < 1.0, "np=1 and np=2 pressures differ by {worst} Pa");
}

/// Half a second, 2500 steps: the pressure noise has grown by then (docs/stability.md), so the kinetic
/// energy bound is 1e-3 M g h (an rms speed near 0.02 m/s); the pressure must still be within 2%.
#[test]
fn hydrostatic_2d_half_second() {
    let l0 = 0.004;
    let m = 998.0 * l0 * l0 * 0.062;
    let a = run_case(&Run {
        name: "hydro2d_long",
        np: 0,
        case: "cases/hydrostatic_2d.toml",
        sets: &[],
        l0,
        level: 0.092,
        mass_scale: m,
        end: 0.5,
        ke_bound: 1e-3,
    });
    println!("2D hydrostatic L2 error at 0.5 s: {:.4}", a.l2);
    assert!(a.l2 <= 0.02, "L2 error {} above 2%", a.l2);
}

/// the source scheme's P = 0 on the surface particles puts the water's top on their centres, l0/2 below the
/// real one: after 0.25 s every layer is low by about 0.35 rho g l0 (docs/validation.md; printed
/// here, not asserted, since it is the defect). With `surface_pressure = "half_spacing"` the zero lies
/// l0/2 outside them, where the free surface of the particle lattice is, so the mean error must be
/// under a third of that displacement's 0.5 rho g l0 (measured +0.12 rho g l0).
#[test]
fn half_spacing_surface_removes_the_level_bias() {
    let l0 = 0.004;
    let m = 998.0 * l0 * l0 * 0.062;
    let run = |name, sets| {
        run_case(&Run {
            name,
            np: 0,
            case: "cases/hydrostatic_2d.toml",
            sets,
            l0,
            level: 0.092,
            mass_scale: m,
            end: 0.25,
            ke_bound: 1e-3,
        })
    };
    let zero = run("hydro2d_zero", &[]);
    let half = run(
        "hydro2d_half",
        &["numerics.surface_pressure=\"half_spacing\""],
    );
    println!(
        "mean error at 0.25 s: P = 0 {:+.3}, half spacing {:+.3} rho g l0 (L2 {:.4} / {:.4})",
        zero.bias, half.bias, zero.l2, half.l2
    );
    assert!(
        half.bias.abs() < 0.5 / 3.0,
        "half-spacing mean error {:+.3} rho g l0, the bound is 1/6",
        half.bias
    );
    assert!(half.l2 <= 0.02, "L2 error {} above 2%", half.l2);
}

#[test]
fn hydrostatic_3d_pressure() {
    // A 0.3 x 0.04 m section at l0 = 5 mm (18 layers of water) keeps this near 40 s; at 8 mm (11 layers)
    // the L2 error is 3.4%, so resolution matters here.
    let l0 = 0.005;
    let m = 998.0 * l0 * l0 * l0;
    let sets = [
        "numerics.l0=0.005",
        "tank.length=0.3",
        "tank.breadth=0.04",
        "fluid.fill_height=0.09",
    ];
    let a = run_case(&Run {
        name: "hydro3d",
        np: 0,
        case: "cases/hydrostatic_3d.toml",
        sets: &sets,
        l0,
        level: 0.09,
        mass_scale: m,
        end: 0.1,
        ke_bound: 1e-4,
    });
    println!("3D hydrostatic L2 error: {:.4}", a.l2);
    // As in 2D, 0.1 s from zero pressure is inside the start-up transient: 4%, as in 2D. The 2% bound
    // is checked on the settled column by hydrostatic_3d_settled_pressure.
    assert!(a.l2 <= 0.04, "L2 error {} above 4%", a.l2);
}

/// 3D still water after it has settled, 0.3-0.5 s, on 2 ranks: the 5 mm section of
/// `cases/hydrostatic_3d.toml` as it stands (surface zero half a spacing outside the surface particles,
/// radii 3.1/3.1; docs/validation.md has the source scheme's P = 0 figures). The column breathes: its mean pressure swings by about 1.5% of rho g h over 0.05-0.1 s, so the
/// settled pressure is each particle's mean over the 11 snapshots 0.3, 0.32, ..., 0.5 s. That mean must be
/// within 2% (L2, particles deeper than 3 l0; measured 1.41% on 1 rank), every instantaneous snapshot within
/// 3% (measured 1.30-2.56%), and the fluid count conserved.
#[test]
fn hydrostatic_3d_settled_pressure() {
    let (l0, level, rho, g) = (0.005, 0.09, 998.0, 9.81);
    let dir = common::scratch("hydro3d_settled");
    let out = common::run(
        2,
        &[
            "run",
            "cases/hydrostatic_3d.toml",
            "-q",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "numerics.l0=0.005",
            "--set",
            "tank.length=0.3",
            "--set",
            "tank.breadth=0.04",
            "--set",
            "fluid.fill_height=0.09",
            "--set",
            "numerics.end_time=0.5",
            "--set",
            "output.snapshot_interval=0.02",
        ],
        900,
    );
    assert!(out.status.success(), "{}", common::text(&out));
    // Stability: the column breathes at about 0.1 m/s; radii 2.1/3.1 grew 0.06 -> 0.54 m/s by 0.5 s
    // (6 mm, docs/validation.md), so a spurious flow shows here before it shows in the pressure.
    let s = Series::read_csv(&dir.join("series.csv")).unwrap();
    let vmax = s
        .column("max_speed")
        .unwrap()
        .iter()
        .fold(0.0_f64, |m, v| m.max(*v));
    println!("3D settled: fastest particle over 0-0.5 s {vmax:.3} m/s");
    assert!(vmax <= 0.25, "a particle reached {vmax} m/s in still water");
    let mut sum: std::collections::BTreeMap<u64, (f64, f64, usize)> = Default::default();
    let mut worst: f64 = 0.0;
    let mut used = 0;
    for k in 15..=25 {
        let snap = read_snapshot(&dir.join(format!("snapshot_{k:06}.h5"))).expect("snapshot");
        assert!(snap.time_s > 0.29, "snapshot {k} at {} s", snap.time_s);
        let pressure = snap.pressure.as_deref().expect("pressure");
        let (mut num, mut den) = (0.0, 0.0);
        for (i, &pi) in pressure.iter().enumerate() {
            if snap.kind[i] != 0 {
                continue;
            }
            let y = snap.position[i * 3 + 1];
            let e = sum.entry(snap.id[i]).or_insert((0.0, 0.0, 0));
            *e = (e.0 + pi, e.1 + y, e.2 + 1);
            if y < level - 3.0 * l0 {
                let exact = rho * g * (level - y);
                num += (pi - exact).powi(2);
                den += exact * exact;
            }
        }
        worst = worst.max((num / den).sqrt());
        used += 1;
    }
    assert_eq!(used, 11);
    assert!(sum.values().all(|v| v.2 == used), "fluid count changed");
    let (mut num, mut den) = (0.0, 0.0);
    for (p, y, n) in sum.values() {
        let (p, y) = (p / *n as f64, y / *n as f64);
        if y < level - 3.0 * l0 {
            let exact = rho * g * (level - y);
            num += (p - exact).powi(2);
            den += exact * exact;
        }
    }
    let l2 = (num / den).sqrt();
    println!("3D settled: time-averaged L2 {l2:.4}, worst snapshot {worst:.4}");
    assert!(l2 <= 0.02, "time-averaged L2 error {l2} above 2%");
    assert!(worst <= 0.03, "a snapshot's L2 error {worst} above 3%");
}

/// The run's snapshot files in time order.
fn snapshots(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut snaps: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let name = p.file_name().unwrap().to_string_lossy().to_string();
            name.starts_with("snapshot_") && name.ends_with(".h5")
        })
        .collect();
    snaps.sort();
    snaps
}

/// `cases/still_water_2d.toml` run to `end` s on 1 rank in a scratch directory `name`: its snapshots.
fn still_water_2d(name: &str, end: f64) -> Vec<std::path::PathBuf> {
    still_water_2d_with(name, end, &[])
}

/// [`still_water_2d`] with the `--set` assignments `sets`.
fn still_water_2d_with(name: &str, end: f64, sets: &[&str]) -> Vec<std::path::PathBuf> {
    let dir = common::scratch(name);
    let end = format!("numerics.end_time={end}");
    let mut args = vec![
        "run",
        "cases/still_water_2d.toml",
        "-q",
        "--out",
        dir.to_str().unwrap(),
        "--set",
        &end,
    ];
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = common::run(0, &args, 300);
    assert!(out.status.success(), "{}", common::text(&out));
    // A row every 10 steps, with Lind shifting and dynamic stabilisation: the budget over steps.
    let s = Series::read_csv(&dir.join("series.csv")).unwrap();
    assert_energy_budget_closes(&s, s.column("potential_energy").unwrap()[0]);
    snapshots(&dir)
}

/// A snapshot of `cases/still_water_2d.toml` (4 mm, 92 mm deep, rho 998, g 9.81): its time, the L2
/// error of the pressure of the fluid deeper than 3 l0 against rho g (h - y), relative, and the
/// fluid's rms speed, m/s.
fn still_water_figures(path: &std::path::Path) -> (f64, f64, f64) {
    still_water_figures_at(path, 0.004, 0.092)
}

/// [`still_water_figures`] of a run of spacing `l0` (m) whose water's top is at `level` (m).
fn still_water_figures_at(path: &std::path::Path, l0: f64, level: f64) -> (f64, f64, f64) {
    let (rho, g) = (998.0, 9.81);
    let s = read_snapshot(path).expect("snapshot");
    let (dim, p) = (s.dim, s.pressure.as_deref().expect("pressure"));
    let vel = s.velocity.as_deref().expect("velocity");
    let (mut num, mut den, mut v2, mut n) = (0.0, 0.0, 0.0, 0usize);
    for k in (0..s.kind.len()).filter(|&k| s.kind[k] == 0) {
        n += 1;
        v2 += (0..dim).map(|a| vel[k * dim + a].powi(2)).sum::<f64>();
        let y = s.position[k * dim + 1];
        if y < level - 3.0 * l0 {
            let exact = rho * g * (level - y);
            num += (p[k] - exact).powi(2);
            den += exact * exact;
        }
    }
    (s.time_s, (num / den).sqrt(), (v2 / n as f64).sqrt())
}

/// The still-water targets on each snapshot of a run of spacing `l0` whose water's top is at `level`:
/// from 0.5 s the pressure of the particles deeper than 3 l0 within 1.5% (L2) of rho g (h - y), from
/// 1 s the fluid's rms speed at most 2 mm/s. Returns (t, rms speed) per snapshot.
fn assert_still_water_targets(
    snaps: &[std::path::PathBuf],
    l0: f64,
    level: f64,
) -> Vec<(f64, f64)> {
    let mut rms_at = Vec::new();
    for path in snaps {
        let (t, l2, rms) = still_water_figures_at(path, l0, level);
        println!(
            "t {t:5.2} s: rms speed {:.2} mm/s, pressure L2 {:.3}%",
            rms * 1e3,
            l2 * 100.0
        );
        if t >= 0.5 - 1e-9 {
            assert!(l2 <= 0.015, "t = {t} s: pressure L2 error {l2} above 1.5%");
        }
        if t >= 1.0 - 1e-9 {
            assert!(rms <= 2.0e-3, "t = {t} s: rms speed {rms} m/s above 2 mm/s");
        }
        rms_at.push((t, rms));
    }
    rms_at
}

/// Still water for 20 s at the CFL step with the consistent gradient (`cases/still_water_2d.toml`: the
/// exact P_j - P_i inside, 3% of the P_min repulsion at the walls, beside the surface the whole
/// repulsion within 1 l0 of a surface particle falling to none at re, predicted walls, the zero at the
/// water's top, the filled surface support, a staggered start and l_DS = 0.95 l0), from zero
/// pressure, 1 rank, a snapshot every 0.5 s. Every snapshot from 0.5 s on must hold the pressure of
/// the particles deeper than 3 l0 within 1.5% (L2) of rho g (h - y) (measured 0.13-0.29%). The
/// fluid's rms speed must stay at or below the 2 mm/s target from 1 s on (measured 0.44-1.81 mm/s),
/// and not grow: its mean over 15-20 s within 1.2x its mean over 5-10 s.
/// docs/stability.md sections 16-17 have the figures.
#[test]
fn still_water_2d_twenty_seconds_at_the_cfl_step() {
    let dir = common::scratch("still_water_2d");
    let out = common::run(
        0,
        &[
            "run",
            "cases/still_water_2d.toml",
            "-q",
            "--out",
            dir.to_str().unwrap(),
        ],
        1200,
    );
    assert!(out.status.success(), "{}", common::text(&out));
    let snaps = snapshots(&dir);
    assert_eq!(snaps.len(), 41, "a snapshot every 0.5 s over 0-20 s");
    let rms_at = assert_still_water_targets(&snaps, 0.004, 0.092);
    let mean = |a: f64, b: f64| {
        let v: Vec<f64> = rms_at
            .iter()
            .filter(|(t, _)| *t >= a - 1e-9 && *t <= b + 1e-9)
            .map(|x| x.1)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (early, late) = (mean(5.0, 10.0), mean(15.0, 20.0));
    println!(
        "mean rms speed 5-10 s {:.2} mm/s, 15-20 s {:.2} mm/s",
        early * 1e3,
        late * 1e3
    );
    assert!(
        late <= 1.2 * early,
        "the noise grows: {late} against {early} m/s"
    );
}

/// Still water in a 0.12 m long section of the TC9 tank with the scheme of `cases/still_water_3d.toml`
/// (3D, 6 mm: the corrected gradient, the walls above the water as air, the mirror surface test),
/// from zero pressure, 3 s on 1 rank, a snapshot every 0.5 s. The section keeps the tank's breadth,
/// depth and spacing, so its front and back walls carry the same contact lines. From 0.5 s on the
/// pressure of the particles deeper than 3 l0 must be within 1.5% (L2) of rho g (h - y), h the
/// lattice's 90 mm (measured 0.03-0.34%); from 1 s on the fluid's rms speed at most the 2 mm/s target
/// (measured 0.40-0.81 mm/s). The same section with the scheme that the case had before (P_min
/// repulsion beside the surface and the walls, the dry walls as walls, the plain surface test)
/// moves at 3.0-6.2 mm/s over 1-3 s (docs/stability.md section 20).
#[test]
fn still_water_3d_section_with_the_dry_walls_as_air() {
    let dir = common::scratch("still_water_3d_section");
    let out = common::run(
        0,
        &[
            "run",
            "cases/still_water_3d.toml",
            "-q",
            "--out",
            dir.to_str().unwrap(),
            "--set",
            "tank.length=0.12",
            "--set",
            "tank.height=0.2",
            "--set",
            "tank.axis_height=0.19",
            "--set",
            "numerics.end_time=3",
            "--set",
            "output.snapshot_interval=0.5",
        ],
        900,
    );
    assert!(out.status.success(), "{}", common::text(&out));
    let snaps = snapshots(&dir);
    assert_eq!(snaps.len(), 7, "a snapshot every 0.5 s over 0-3 s");
    assert_still_water_targets(&snaps, 0.006, 0.090);
}

/// Still water with `ppe_walls = "predicted"` (`cases/still_water_2d.toml`, theta 0.03), 3 s from zero
/// pressure: the bottom row sits at its lattice height and carries no standing velocity. With
/// `"hydrostatic"` the rows' head and the walls in the divergence both hold the water up, the bottom
/// row rises 0.2-0.3 l0, and the shift's floor pushes it back each step: it keeps a mean upward
/// velocity of 6-8 mm/s while it stays in place (docs/stability.md section 13). Bounds, over the
/// snapshots at 1-3 s, on the fluid of the bottom row more than 4 l0 from the end walls: mean height
/// within 0.1 l0 of the lattice's 0.5 l0 (measured 0.507-0.508), mean vertical velocity within 1 mm/s
/// of zero (measured 0.13-0.26 mm/s).
#[test]
fn predicted_walls_leave_the_bottom_row_at_rest() {
    let l0 = 0.004;
    let snaps = still_water_2d("still_water_predicted", 3.0);
    let first = read_snapshot(&snaps[0]).expect("snapshot");
    let dim = first.dim;
    let fluid_xy = |s: &mps_petsc::io::SnapshotOwned| -> Vec<(f64, f64, f64)> {
        let vel = s.velocity.as_deref().expect("velocity");
        (0..s.kind.len())
            .filter(|&k| s.kind[k] == 0)
            .map(|k| {
                (
                    s.position[k * dim],
                    s.position[k * dim + 1],
                    vel[k * dim + 1],
                )
            })
            .collect()
    };
    let lattice = fluid_xy(&first);
    let fold = |f: fn(f64, f64) -> f64, init: f64, pick: fn(&(f64, f64, f64)) -> f64| {
        lattice.iter().map(pick).fold(init, f)
    };
    let bottom = fold(f64::min, f64::INFINITY, |p| p.1) - 0.5 * l0;
    let (left, right) = (
        fold(f64::min, f64::INFINITY, |p| p.0) - 0.5 * l0,
        fold(f64::max, f64::NEG_INFINITY, |p| p.0) + 0.5 * l0,
    );
    let mut checked = 0;
    for path in &snaps {
        let s = read_snapshot(path).expect("snapshot");
        if s.time_s < 1.0 - 1e-9 {
            continue;
        }
        let row: Vec<_> = fluid_xy(&s)
            .into_iter()
            .filter(|&(x, y, _)| x - left > 4.0 * l0 && right - x > 4.0 * l0 && y - bottom < l0)
            .collect();
        assert!(
            row.len() > 150,
            "t = {} s: {} in the bottom row",
            s.time_s,
            row.len()
        );
        let n = row.len() as f64;
        let height = row.iter().map(|p| (p.1 - bottom) / l0).sum::<f64>() / n;
        let vy = row.iter().map(|p| p.2).sum::<f64>() / n;
        println!(
            "t {:.2} s: bottom row at {height:.3} l0, mean vy {:.2} mm/s",
            s.time_s,
            vy * 1e3
        );
        assert!(
            (height - 0.5).abs() <= 0.1,
            "t = {} s: bottom row at {height} l0",
            s.time_s
        );
        assert!(
            vy.abs() <= 1e-3,
            "t = {} s: bottom row mean vy {vy} m/s",
            s.time_s
        );
        checked += 1;
    }
    assert!(checked >= 4, "{checked} snapshots at 1-3 s");
}

/// The free surface of `cases/still_water_2d.toml` over its first second, from zero pressure, 1 rank,
/// on the square start (`fluid.staggered_rows = 0`: the shifted rows of a staggered start settle by
/// up to 0.11 l0 on their own; docs/stability.md section 14). Two bounds, at the snapshots of 0.5 and
/// 1 s:
/// - the three top rows of the lattice, more than 0.1 m from the end walls, keep their mean height
///   within 0.1 l0 of where they started (measured within 0.046 l0). With `ppe_surface = "cut"` the
///   rows' missing support reads as dP/dn = 0 beyond the surface, over-pressures them, and the top
///   row rises 0.27 l0 by 0.5 s;
/// - the fluid within 3 l0 of the level and of an end wall stays below 20 mm/s rms (measured 8.8 and
///   14.4 mm/s). With the walls in P_min, their extrapolated pressure clamped at 0 above the water
///   sits below the half-spacing surface value and drives the contact lines to 42-63 mm/s.
#[test]
fn surface_rows_hold_their_height_and_the_contact_lines_stay_quiet() {
    let (l0, level) = (0.004, 0.092);
    let snaps = still_water_2d_with("still_water_surface", 1.0, &["fluid.staggered_rows=0"]);
    let first = read_snapshot(&snaps[0]).expect("snapshot");
    let dim = first.dim;
    let fluid = |s: &mps_petsc::io::SnapshotOwned| -> std::collections::HashMap<u64, [f64; 4]> {
        let vel = s.velocity.as_deref().expect("velocity");
        (0..s.kind.len())
            .filter(|&k| s.kind[k] == 0)
            .map(|k| {
                let (x, y) = (s.position[k * dim], s.position[k * dim + 1]);
                (s.id[k], [x, y, vel[k * dim], vel[k * dim + 1]])
            })
            .collect()
    };
    let start = fluid(&first);
    let xs = || start.values().map(|p| p[0]);
    let left = xs().fold(f64::INFINITY, f64::min) - 0.5 * l0;
    let right = xs().fold(f64::NEG_INFINITY, f64::max) + 0.5 * l0;
    let top_row = (level / l0).round() as i64 - 1;
    let mut checked = 0;
    for path in &snaps[1..] {
        let s = read_snapshot(path).expect("snapshot");
        let now = fluid(&s);
        for depth in 0..3 {
            let row = top_row - depth;
            let rises: Vec<f64> = start
                .iter()
                .filter(|(_, p)| {
                    (p[1] / l0).floor() as i64 == row && p[0] - left > 0.1 && right - p[0] > 0.1
                })
                .filter_map(|(id, p)| now.get(id).map(|q| (q[1] - p[1]) / l0))
                .collect();
            assert!(rises.len() > 150, "row {row}: {} particles", rises.len());
            let rise = rises.iter().sum::<f64>() / rises.len() as f64;
            println!("t {:.2} s: row {row} risen {rise:+.3} l0", s.time_s);
            assert!(
                rise.abs() <= 0.1,
                "t = {} s: row {row} moved {rise} l0",
                s.time_s
            );
        }
        let contact: Vec<f64> = now
            .values()
            .filter(|q| level - q[1] < 3.0 * l0 && (q[0] - left).min(right - q[0]) < 3.0 * l0)
            .map(|q| q[2] * q[2] + q[3] * q[3])
            .collect();
        assert!(contact.len() >= 10, "{} contact particles", contact.len());
        let rms = (contact.iter().sum::<f64>() / contact.len() as f64).sqrt();
        println!(
            "t {:.2} s: contact lines at {:.2} mm/s rms",
            s.time_s,
            rms * 1e3
        );
        assert!(
            rms <= 0.02,
            "t = {} s: contact lines at {rms} m/s",
            s.time_s
        );
        checked += 1;
    }
    assert_eq!(checked, 2, "snapshots at 0.5 and 1 s");
}

/// Khayyer & Gotoh's higher-order operators on still water, each alone in `cases/still_water_2d.toml`,
/// 2 s from zero pressure on 1 rank: the pressure must build up to rho g (h - y) within 1.5% (L2,
/// particles deeper than 3 l0) at every snapshot from 0.5 s on, as with the case's own operators.
/// Measured over 0.5-2 s: HS 0.26-0.28%, HL 0.25-0.43%. The rms speed must stay below 10 mm/s
/// (measured at most 1.8 with HS, 4.1 with HL; docs/stability.md section 15 has them on the square
/// start).
#[test]
fn higher_order_operators_build_the_hydrostatic_pressure() {
    for (name, set) in [
        ("still_water_hs", "numerics.ppe_source=\"hs\""),
        ("still_water_hl", "numerics.ppe_laplacian=\"higher_order\""),
    ] {
        let snaps = still_water_2d_with(name, 2.0, &[set]);
        assert_eq!(snaps.len(), 5, "{set}: a snapshot every 0.5 s over 0-2 s");
        for path in &snaps[1..] {
            let (t, l2, rms) = still_water_figures(path);
            println!(
                "{set}, t {t:4.2} s: pressure L2 {:.3}%, rms speed {:.2} mm/s",
                l2 * 100.0,
                rms * 1e3
            );
            assert!(l2 <= 0.015, "{set}, t = {t} s: pressure L2 {l2} above 1.5%");
            assert!(
                rms <= 0.01,
                "{set}, t = {t} s: rms speed {rms} m/s above 10 mm/s"
            );
        }
    }
}
