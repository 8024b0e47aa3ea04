//! Invalid cases: each must be rejected with an error naming the file, the key and the reason.
//! A valid case must round-trip through serialisation unchanged.
mod common;

use mps_petsc::config::case::Case;
use mps_petsc::mps::step::FluidParams;
use mps_petsc::tank::side_walls::SideWallShear;
use std::path::Path;

const FILE: &str = "cases/antiroll_2d.toml";

fn base() -> String {
    std::fs::read_to_string(common::repo().join(FILE)).expect("read base case")
}

fn load(text: &str, sets: &[&str]) -> Result<Case, String> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Case::from_str_with(text, FILE, &common::repo().join("cases"), &sets).map_err(|e| e.to_string())
}

#[test]
fn invalid_cases_are_rejected_with_file_key_and_reason() {
    // (override, words that the message must contain)
    let table: &[(&str, &[&str])] = &[
        ("tank.length=0.0", &["tank.length", "positive"]),
        ("tank.height=-1.0", &["tank.height", "positive"]),
        ("tank.breadth=\"wide\"", &["breadth", "invalid type"]),
        (
            "fluid.fill_height=0.6",
            &["fluid.fill_height", "above the tank height"],
        ),
        ("fluid.density=-998.0", &["fluid.density", "positive"]),
        (
            "fluid.kinematic_viscosity=-1e-6",
            &["fluid.kinematic_viscosity", "non-negative"],
        ),
        ("fluid.region_x=[0.5, 0.2]", &["fluid.region_x"]),
        (
            "fluid.region_x=[0.0, 2.0]",
            &["fluid.region_x", "tank.length"],
        ),
        ("numerics.dimension=4", &["numerics.dimension", "2 or 3"]),
        ("numerics.l0=0.0", &["numerics.l0", "positive"]),
        // 2D at 1 um: 8.3e10 fluid particles, some 100 TB, more than any one machine has.
        (
            "numerics.l0=1e-6",
            &["numerics.l0", "particles", "of memory", "available"],
        ),
        ("numerics.dt=0.0", &["numerics.dt", "positive"]),
        ("numerics.dt=-2e-4", &["numerics.dt", "positive"]),
        ("numerics.end_time=-1.0", &["numerics.end_time", "positive"]),
        (
            "numerics.re_number_density=0.8",
            &["numerics.re_number_density", "exceed 1"],
        ),
        (
            "numerics.re_laplacian=0.5",
            &["numerics.re_laplacian", "exceed 1"],
        ),
        ("numerics.gamma=2.0", &["numerics.gamma"]),
        (
            "numerics.density_speed=-0.2",
            &["numerics.density_speed", "positive"],
        ),
        (
            "numerics.dry_walls=\"damp\"",
            &["dry_walls", "unknown variant"],
        ),
        (
            "numerics.dt_policy=\"sometimes\"",
            &["dt_policy", "unknown variant"],
        ),
        (
            "numerics.list_rebuild=\"sometimes\"",
            &["list_rebuild", "unknown variant"],
        ),
        (
            "numerics.unknown_knob=1",
            &["unknown key", "unknown_knob", "expected one of"],
        ),
        (
            "roll.slider.file=\"data/missing.csv\"",
            &["roll.slider.file", "does not exist"],
        ),
        ("roll.inertia=0.0", &["roll.inertia", "positive"]),
        ("roll.substeps=0", &["roll.substeps"]),
        ("motion.mode=\"wobble\"", &["mode", "unknown variant"]),
        ("motion.heel_deg=120.0", &["motion.heel_deg"]),
        (
            "output.fields=[\"pressure\", \"colour\"]",
            &["output.fields", "colour"],
        ),
        (
            "output.fields=[\"position\", \"velocity\"]",
            &["output.fields", "must hold \"kind\""],
        ),
        ("output.series_every=0", &["output.series_every"]),
        ("solver.rtol=0.0", &["solver.rtol"]),
        ("solver.pc_type=\"hy pre\"", &["solver.pc_type"]),
    ];
    let text = base();
    for (set, words) in table {
        let err = match load(&text, &[set]) {
            Ok(_) => panic!("--set {set} was accepted"),
            Err(e) => e,
        };
        assert!(
            err.contains(FILE),
            "--set {set}: message does not name the file: {err}"
        );
        for w in *words {
            assert!(err.contains(w), "--set {set}: message lacks {w:?}: {err}");
        }
    }
    // Text-level faults.
    let err = load("[tank\nlength = 1", &[]).unwrap_err();
    assert!(err.contains(FILE) && err.contains("syntax"), "{err}");
    let err = load(&text.replace("[motion]", "[motion]\nspeed = 3"), &[]).unwrap_err();
    assert!(
        err.contains("unknown key") && err.contains("speed"),
        "{err}"
    );
    let err = load(&text.replace("[roll]", "[roll_system]"), &[]).unwrap_err();
    assert!(err.contains("roll_system"), "{err}");
    let err = load(&text.replace("mode = \"coupled\"", "mode = \"fixed\""), &[]).unwrap_err();
    assert!(err.contains("[roll] section is only used"), "{err}");
}

#[test]
fn valid_case_round_trips() {
    let case = load(&base(), &[]).expect("base case is valid");
    let again = toml::to_string(&case).expect("serialise");
    let back = load(&again, &[]).expect("round-tripped case is valid");
    assert_eq!(toml::to_string(&back).unwrap(), again);
    assert_eq!(back.numerics.l0, 0.004);
    assert_eq!(back.numerics.dt, 2e-4);
    assert_eq!(back.tank.breadth, 0.062);
}

#[test]
fn side_wall_models_reach_the_predictor_in_2d_and_are_rejected_in_3d() {
    let text = base();
    for (value, name) in [
        ("\"stokes_layer\"", "stokes_layer"),
        ("\"channel\"", "channel"),
    ] {
        let set = format!("fluid.side_walls={value}");
        let case = load(&text, &[&set, "fluid.side_wall_omega=3.0"]).expect("valid in 2D");
        let (b, nu) = (case.tank.breadth, case.fluid.kinematic_viscosity);
        let want = match name {
            "channel" => SideWallShear::channel(b, nu, 3.0),
            _ => SideWallShear::stokes_layers(b, nu, 3.0),
        };
        assert_eq!(FluidParams::from_case(&case).side_walls, Some(want));
        let err = load(&text, &[&set, "numerics.dimension=3"]).unwrap_err();
        assert!(
            err.contains("fluid.side_walls") && err.contains(&format!("\"{name}\" models")),
            "{err}"
        );
    }
    let case = load(&text, &["fluid.side_walls=\"none\""]).unwrap();
    assert_eq!(FluidParams::from_case(&case).side_walls, None);
}

#[test]
fn every_shipped_case_is_valid() {
    for entry in std::fs::read_dir(common::repo().join("cases")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            Case::load(&p, &[]).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        }
    }
}

#[test]
fn binary_exits_nonzero_naming_file_and_key() {
    let dir = common::scratch("bad_case");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        base().replace("[fluid]", "[fluid]\ncolour = \"blue\""),
    )
    .unwrap();
    for np in [0, 2] {
        let out = common::run(np, &["check", bad.to_str().unwrap()], 60);
        let t = common::text(&out);
        assert!(!out.status.success(), "accepted on {np} ranks: {t}");
        assert!(t.contains("bad.toml") && t.contains("colour"), "{t}");
        assert!(!t.contains("panicked"), "{t}");
    }
    let out = common::run(0, &["check", "cases/does_not_exist.toml"], 30);
    let t = common::text(&out);
    assert!(
        !out.status.success() && t.contains("does_not_exist.toml"),
        "{t}"
    );
    let out = common::run(
        0,
        &["run", "cases/empty_tank.toml", "--out", "/proc/forbidden"],
        30,
    );
    let t = common::text(&out);
    assert!(
        !out.status.success() && t.contains("/proc/forbidden"),
        "{t}"
    );
    let _ = Path::new("");
}

/// The Verlet skin left out follows the step: 0.2 l0 with the fixed step, 5 cfl with the CFL step
/// (clamped to 2 l0); a value set in the case wins.
#[test]
fn the_default_skin_follows_the_time_step_policy() {
    let skin = |sets: &[&str]| {
        let c = load(&base(), sets).expect("valid case");
        let fp = FluidParams::from_case(&c);
        (c.numerics.skin(), fp.skin / c.numerics.l0)
    };
    let fixed = skin(&["numerics.dt_policy=\"fixed\""]);
    assert!(
        (fixed.0 - 0.2).abs() < 1e-12 && (fixed.1 - 0.2).abs() < 1e-9,
        "{fixed:?}"
    );
    let cfl = skin(&["numerics.dt_policy=\"cfl\"", "numerics.cfl=0.3"]);
    assert!(
        (cfl.0 - 1.5).abs() < 1e-12 && (cfl.1 - 1.5).abs() < 1e-9,
        "{cfl:?}"
    );
    let high = skin(&["numerics.dt_policy=\"cfl\"", "numerics.cfl=0.6"]);
    assert!((high.0 - 2.0).abs() < 1e-12, "{high:?}");
    let set = skin(&["numerics.dt_policy=\"cfl\"", "numerics.skin=0.4"]);
    assert!((set.0 - 0.4).abs() < 1e-12, "{set:?}");
}

/// The walls above the water can be air only where the walls are outside the PPE.
#[test]
fn dry_walls_as_air_need_walls_outside_the_ppe() {
    let sets = [
        "numerics.dry_walls=\"air\"",
        "numerics.wall_pressure=\"ppe\"",
    ];
    let err = load(&base(), &sets).expect_err("air walls that solve the PPE");
    for word in [FILE, "numerics.dry_walls", "wall_pressure"] {
        assert!(err.contains(word), "{word} missing from: {err}");
    }
    assert!(load(&base(), &sets[..1]).is_ok());
}

/// With `density_speed` the density term's weight follows the step as (c_n dt / l0)^2, so its
/// stiffness gamma rho / dt^2 = rho c_n^2 / l0^2 is the same at every step (capped at gamma = 1);
/// without it gamma is the case's at any step. ECS, which has no such weight, rejects the key.
#[test]
fn the_density_speed_sets_a_stiffness_independent_of_the_step() {
    let c = load(&base(), &["numerics.density_speed=0.2"]).expect("valid case");
    let fp = FluidParams::from_case(&c);
    let l0 = c.numerics.l0;
    let stiffness = |dt: f64| fp.gamma_at(dt) * fp.density / (dt * dt);
    let want = fp.density * 0.04 / (l0 * l0);
    for dt in [2e-4, 6e-4, 2e-3] {
        let s = stiffness(dt);
        assert!(
            (s - want).abs() < 1e-9 * want,
            "dt {dt}: {s} against {want}"
        );
    }
    // At 4 mm and the still-water step of the CFL cases, 0.2 m/s is the default gamma.
    assert!((fp.gamma_at(2e-3) - 0.01).abs() < 1e-15);
    assert_eq!(fp.gamma_at(0.1), 1.0, "the weight is capped at 1");
    let fixed = FluidParams::from_case(&load(&base(), &["numerics.gamma=0.02"]).unwrap());
    assert_eq!((fixed.gamma_at(2e-4), fixed.gamma_at(2e-3)), (0.02, 0.02));
    let err = load(
        &base(),
        &["numerics.density_speed=0.2", "numerics.ppe_source=\"ecs\""],
    )
    .unwrap_err();
    assert!(
        err.contains("numerics.density_speed") && err.contains("ecs"),
        "{err}"
    );
}
