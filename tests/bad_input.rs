//! Bad input through the binary: every malformed or impossible case must exit non-zero with a message
//! naming the file, the key and the reason, without a panic, on 1 rank and on 2 (mpirun), each bounded by
//! a timeout so that a hang fails the test.
mod common;

use std::path::Path;

const BASE: &str = "cases/antiroll_2d.toml";
/// The 3D TC9 tank.
const TC9: &str = "cases/antiroll.toml";

struct Bad {
    what: &'static str,
    args: Vec<String>,
    /// Words the message must contain (the file, the key, the reason).
    words: Vec<String>,
}

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

/// `check BASE --set KEY=VALUE`, expecting the base file, the key and `reason`.
fn set(what: &'static str, assignment: &str, key: &str, reason: &str) -> Bad {
    Bad {
        what,
        args: s(&["check", BASE, "--set", assignment]),
        words: s(&[BASE, key, reason]),
    }
}

fn table(dir: &Path) -> Vec<Bad> {
    let base = std::fs::read_to_string(common::repo().join(BASE)).unwrap();
    let write = |name: &str, text: &str| -> String {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    // Case files with text-level faults.
    let syntax = write("syntax.toml", &base.replace("[numerics]", "[numerics\n"));
    let wrong_type = write(
        "wrong_type.toml",
        &base.replace("l0 = 0.004", "l0 = \"four mm\""),
    );
    let unknown = write(
        "unknown_key.toml",
        &base.replace("[fluid]", "[fluid]\ncolour = \"blue\""),
    );
    let section = write(
        "unknown_section.toml",
        &format!("{base}\n[turbulence]\nmodel = \"les\"\n"),
    );
    // Slider records with a NaN and with a time that goes back.
    let record = "t_s,xi_mm,xi_dot_mm_s\n0.0,0.0,0.0\n0.1,1.0,10.0\n0.2,NaN,10.0\n0.3,3.0,10.0\n";
    let nan_csv = write("nan_record.csv", record);
    let back_csv = write(
        "backwards_record.csv",
        "t_s,xi_mm,xi_dot_mm_s\n0.0,0.0,0.0\n0.1,1.0,10.0\n0.05,2.0,10.0\n",
    );
    let slider = |file: &str| {
        format!(
            "roll.slider={{ kind = \"table\", file = \"{file}\", time_column = \"t_s\", value_column = \"xi_mm\", rate_column = \"xi_dot_mm_s\", scale = 0.001 }}"
        )
    };
    // An output directory below a regular file: root ignores permissions, but not this.
    let plain = write("plain_file", "not a directory");
    let unwritable = format!("{plain}/out");

    vec![
        Bad {
            what: "TOML syntax error",
            args: s(&["check", &syntax]),
            words: s(&["syntax.toml", "syntax error"]),
        },
        Bad {
            what: "wrong type in the file",
            args: s(&["check", &wrong_type]),
            words: s(&["wrong_type.toml", "l0", "invalid type"]),
        },
        set(
            "wrong type by --set",
            "tank.breadth=\"wide\"",
            "breadth",
            "invalid type",
        ),
        Bad {
            what: "unknown key",
            args: s(&["check", &unknown]),
            words: s(&[
                "unknown_key.toml",
                "colour",
                "unknown key",
                "expected one of",
            ]),
        },
        Bad {
            what: "unknown section",
            args: s(&["check", &section]),
            words: s(&["unknown_section.toml", "turbulence", "unknown key"]),
        },
        set("zero length", "tank.length=0.0", "tank.length", "positive"),
        set(
            "negative height",
            "tank.height=-0.5",
            "tank.height",
            "positive",
        ),
        set("zero spacing", "numerics.l0=0.0", "numerics.l0", "positive"),
        set(
            "negative spacing",
            "numerics.l0=-0.004",
            "numerics.l0",
            "positive",
        ),
        set(
            "fluid above the tank",
            "fluid.fill_height=0.6",
            "fluid.fill_height",
            "above the tank height",
        ),
        set(
            "fluid beside the tank",
            "fluid.region_x=[0.0, 2.0]",
            "fluid.region_x",
            "tank.length",
        ),
        set(
            "number-density radius below l0",
            "numerics.re_number_density=0.8",
            "numerics.re_number_density",
            "exceed 1",
        ),
        set(
            "Laplacian radius below l0",
            "numerics.re_laplacian=0.5",
            "numerics.re_laplacian",
            "exceed 1",
        ),
        set("zero dt", "numerics.dt=0.0", "numerics.dt", "positive"),
        set(
            "a surface ramp beyond the radius",
            "numerics.surface_pmin_ramp=3.5",
            "numerics.surface_pmin_ramp",
            "re_number_density",
        ),
        set(
            "a surface spacing of the stabilisation beyond 1.2 l0",
            "numerics.ds_surface_alpha=1.5",
            "numerics.ds_surface_alpha",
            "(0, 1.2]",
        ),
        set(
            "mirror walls without the dynamic stabilisation",
            "numerics.ds_walls=mirror",
            "numerics.ds_walls",
            "collision_model = \"dynamic_stabilization\"",
        ),
        set(
            "negative dt",
            "numerics.dt=-2e-4",
            "numerics.dt",
            "positive",
        ),
        set(
            "NaN dt",
            "numerics.dt=nan",
            "numerics.dt",
            "positive finite",
        ),
        set(
            "negative end time",
            "numerics.end_time=-1.0",
            "numerics.end_time",
            "positive",
        ),
        set(
            "missing data file",
            "roll.slider.file=\"data/missing.csv\"",
            "roll.slider.file",
            "does not exist",
        ),
        Bad {
            what: "NaN in the excitation record",
            args: s(&["check", BASE, "--set", &slider(&nan_csv)]),
            words: s(&[BASE, "roll.slider.file", "nan_record.csv", "line 4", "NaN"]),
        },
        Bad {
            what: "time going back in the excitation record",
            args: s(&["check", BASE, "--set", &slider(&back_csv)]),
            words: s(&[
                BASE,
                "roll.slider.file",
                "backwards_record.csv",
                "not strictly greater",
            ]),
        },
        set(
            "3D-only key in a 2D case",
            "fluid.region_z=[0.0, 0.03]",
            "fluid.region_z",
            "3D-only",
        ),
        set(
            "2D side-wall layers in a 3D run",
            "numerics.dimension=3",
            "fluid.side_walls",
            "2D run leaves out",
        ),
        set(
            "negative side-wall frequency",
            "fluid.side_wall_omega=-1.0",
            "fluid.side_wall_omega",
            "must be > 0",
        ),
        set(
            "Smagorinsky constant without the SPS model",
            "fluid.sps_cs=0.1",
            "fluid.sps_cs",
            "fluid.turbulence is \"none\"",
        ),
        Bad {
            what: "Smagorinsky constant out of range",
            args: s(&[
                "check",
                BASE,
                "--set",
                "fluid.turbulence=\"sps\"",
                "--set",
                "fluid.sps_cs=1.5",
            ]),
            words: s(&[BASE, "fluid.sps_cs", "must lie in [0, 1]"]),
        },
        set(
            "dimension 4",
            "numerics.dimension=4",
            "numerics.dimension",
            "2 or 3",
        ),
        set(
            "unknown motion mode",
            "motion.mode=\"wobble\"",
            "mode",
            "unknown variant",
        ),
        set(
            "negative checkpoint interval",
            "output.checkpoint_interval=-1.0",
            "output.checkpoint_interval",
            "non-negative",
        ),
        set(
            "zero inertia",
            "roll.inertia=0.0",
            "roll.inertia",
            "positive",
        ),
        Bad {
            what: "linear model of an empty tank",
            args: s(&[
                "linear",
                "cases/empty_tank.toml",
                "--out",
                &dir.join("lin").display().to_string(),
            ]),
            words: s(&["cases/empty_tank.toml", "fluid.fill_height", "needs water"]),
        },
        Bad {
            what: "linear model with a damping ratio of 1.5",
            args: s(&["linear", BASE, "--zeta", "1.5"]),
            words: s(&["--zeta", "1.5"]),
        },
        Bad {
            // 0.9 x 0.092 x 0.062 m of water at 0.1 um: 5.13e18 fluid particles, refused before the
            // lattice is built (it would exhaust the memory and be killed without a word).
            what: "spacing too fine for the memory",
            args: s(&["check", TC9, "--set", "numerics.l0=1e-7"]),
            words: s(&[
                TC9,
                "numerics.l0",
                "5.13e18 particles",
                "memory",
                "available",
            ]),
        },
        Bad {
            what: "run with a spacing too fine for the memory",
            args: s(&[
                "run",
                TC9,
                "--set",
                "numerics.l0=1e-7",
                "-q",
                "--out",
                &dir.join("fine_out").display().to_string(),
            ]),
            words: s(&[TC9, "numerics.l0", "particles", "memory", "available"]),
        },
        Bad {
            what: "missing case file",
            args: s(&["check", "cases/no_such_case.toml"]),
            words: s(&["no_such_case.toml", "cannot read"]),
        },
        Bad {
            what: "unwritable output directory",
            args: s(&[
                "run",
                BASE,
                "--set",
                "numerics.l0=0.008",
                "--max-steps",
                "1",
                "-q",
                "--out",
                &unwritable,
            ]),
            words: s(&[BASE, "output.directory", &unwritable]),
        },
        Bad {
            what: "missing restart file",
            args: s(&[
                "run",
                BASE,
                "--set",
                "numerics.l0=0.008",
                "-q",
                "--out",
                &dir.join("restart_out").display().to_string(),
                "--restart",
                "out/no_such_checkpoint.h5",
            ]),
            words: s(&["no_such_checkpoint.h5", "no such file"]),
        },
    ]
}

fn check_one(np: usize, c: &Bad) -> Vec<String> {
    let args: Vec<&str> = c.args.iter().map(String::as_str).collect();
    let out = common::run(np, &args, 90);
    let t = common::text(&out);
    if out.status.success() {
        return vec![format!("{} (np {np}): accepted\n{t}", c.what)];
    }
    // 101 is Rust's panic exit code; "panicked" its message.
    if out.status.code() == Some(101) || t.contains("panicked") {
        return vec![format!("{} (np {np}): panicked\n{t}", c.what)];
    }
    c.words
        .iter()
        .filter(|w| !t.contains(w.as_str()))
        .map(|w| format!("{} (np {np}): message lacks {w:?}:\n{t}", c.what))
        .collect()
}

fn check_all(np: usize, dir: &Path) {
    let cases = table(dir);
    assert!(cases.len() >= 20, "{} cases", cases.len());
    // A rejected case mostly waits (mpirun takes ~2 s to wind down a failed job), so four run at once.
    let failures: Vec<String> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..4)
            .map(|w| {
                let cases = &cases;
                scope.spawn(move || {
                    cases
                        .iter()
                        .skip(w)
                        .step_by(4)
                        .flat_map(|c| check_one(np, c))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|h| h.join().expect("worker"))
            .collect()
    });
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn bad_input_is_rejected_on_one_rank() {
    let dir = common::scratch("bad_input_np1");
    check_all(0, &dir);
}

#[test]
fn bad_input_is_rejected_on_two_ranks() {
    let dir = common::scratch("bad_input_np2");
    check_all(2, &dir);
}

#[test]
fn bad_fault_injection_spec_is_rejected() {
    let dir = common::scratch("bad_inject");
    let mut cmd = common::command(
        0,
        &[
            "run",
            "cases/empty_tank.toml",
            "-q",
            "--max-steps",
            "2",
            "--out",
            dir.to_str().unwrap(),
        ],
    );
    cmd.env("MPS_INJECT_FAULT", "meltdown@step=1");
    let out = common::run_command(cmd, "mps-petsc with a bad MPS_INJECT_FAULT", 30);
    let t = common::text(&out);
    assert!(!out.status.success(), "{t}");
    assert!(
        t.contains("MPS_INJECT_FAULT") && t.contains("unknown kind"),
        "{t}"
    );
}

#[test]
fn an_error_is_printed_once_under_mpirun() {
    // Both ranks find the same case error, and rank 0's unwritable output directory is agreed by both:
    // the report must be one whole line from rank 0, not one per rank (nor two run together).
    let dir = common::scratch("bad_input_once");
    let plain = dir.join("plain_file");
    std::fs::write(&plain, "not a directory").unwrap();
    let unwritable = format!("{}/out", plain.display());
    let runs = [
        (
            s(&["check", BASE, "--set", "numerics.l0=0.0"]),
            "key `numerics.l0`",
        ),
        (
            s(&[
                "run",
                BASE,
                "--set",
                "numerics.l0=0.008",
                "--max-steps",
                "1",
                "-q",
                "--out",
                &unwritable,
            ]),
            "key `output.directory`",
        ),
    ];
    for (args, key) in &runs {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = common::run(2, &a, 90);
        let t = common::text(&out);
        assert!(!out.status.success(), "{a:?}: accepted\n{t}");
        assert_eq!(t.matches(key).count(), 1, "{a:?}: not once\n{t}");
        let line = t.lines().find(|l| l.contains(key)).unwrap();
        assert!(line.starts_with("error: "), "{a:?}: {line}");
        assert!(!t.contains("(rank 1)"), "{a:?}\n{t}");
    }
}
