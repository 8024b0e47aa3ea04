//! Every case key with its unit, default and meaning: `mps-petsc keys` prints the table that docs/keys.md
//! holds verbatim. Tests check the table against the schema itself (case.rs, schemes.rs, probes.rs):
//! the keys each section accepts (from serde's unknown-key message), which keys are required, and every
//! default (from a parsed minimal case serialized back to TOML), so the table cannot drift from the code.

/// A key's default.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyDefault {
    /// Must be given (within its section, or within its signal kind).
    Required,
    /// The value when the key is left out, as a TOML literal.
    Toml(&'static str),
    /// A TOML literal (checked) shown as the text (for long values).
    Shown(&'static str, &'static str),
    /// Left out means "not set"; the text says what that does.
    Unset(&'static str),
}

/// One row of the table.
#[derive(Debug, Clone, Copy)]
pub struct Key {
    /// `section.key`; `signal.*` rows are the keys of `motion.prescribed` and `roll.slider`.
    pub path: &'static str,
    pub unit: &'static str,
    pub default: KeyDefault,
    pub meaning: &'static str,
}

const fn k(
    path: &'static str,
    unit: &'static str,
    default: KeyDefault,
    meaning: &'static str,
) -> Key {
    Key {
        path,
        unit,
        default,
        meaning,
    }
}

use KeyDefault::{Required as R, Shown, Toml as T, Unset};

/// The table, in the order of docs/keys.md.
/// The TOML literal a key takes when left out, if it has one.
pub fn default_literal(path: &str) -> Option<&'static str> {
    KEYS.iter()
        .find(|k| k.path == path)
        .and_then(|k| match k.default {
            KeyDefault::Toml(v) | KeyDefault::Shown(v, _) => Some(v),
            _ => None,
        })
}

pub const KEYS: &[Key] = &[
    k("title", "", T("\"\""), "free text shown by `check`"),
    k("tank.length", "m", R, "inner length along x (the roll plane)"),
    k("tank.height", "m", R, "inner height along y"),
    k("tank.breadth", "m", R, "inner breadth along z; in 2D it scales masses and moments"),
    k("tank.axis_height", "m", T("0.0"), "roll axis above the inner bottom; the axis is at mid-length, parallel to z"),
    k("tank.lid", "", T("false"), "closed tank: a lid of wall particles at the top"),
    k("motion.mode", "", R, "`\"fixed\"` (held at `heel_deg`), `\"prescribed\"` (roll from `prescribed`) or `\"coupled\"` (roll equation, `[roll]`)"),
    k("motion.heel_deg", "deg", T("0.0"), "constant heel in fixed mode, counter-clockwise positive"),
    k("motion.prescribed", "signal, deg", Unset("required with mode = \"prescribed\""), "the roll angle in time (a signal, below)"),
    k("motion.initial_phi_deg", "deg", T("0.0"), "initial roll angle (coupled mode)"),
    k("motion.initial_phi_dot", "rad/s", T("0.0"), "initial roll rate (coupled mode)"),
    k("roll.inertia", "kg m2", R, "I0, inertia of the empty structure about the axis (`[roll]`: coupled mode only)"),
    k("roll.static_moment", "kg m", R, "S_G, static moment of the structure (negative: centre of gravity below the axis)"),
    k("roll.slider_mass", "kg", R, "m, the sliding mass"),
    k("roll.friction_moment", "N m", R, "K, dry friction moment"),
    k("roll.linear_damping", "N m s", R, "B, linear damping"),
    k("roll.sign_smoothing", "rad/s", T("0.001"), "eps of tanh(phi'/eps), the smoothed sign(phi')"),
    k("roll.substeps", "", T("4"), "RK4 sub-steps of the roll equation per fluid step"),
    k("roll.slider", "signal, m", R, "the slider position xi(t) along the rail (a signal, below)"),
    k("signal.kind", "", R, "`\"sine\"`: amplitude sin(omega t + phase); `\"table\"`: a CSV file"),
    k("signal.amplitude", "m or deg", R, "sine: amplitude (m for the slider, deg for a prescribed roll)"),
    k("signal.omega", "rad/s", R, "sine: angular frequency"),
    k("signal.phase", "rad", T("0.0"), "sine: phase"),
    k("signal.file", "path", R, "table: CSV file, relative to the case file"),
    k("signal.time_column", "", R, "table: the time column (s)"),
    k("signal.value_column", "", R, "table: the value column"),
    k("signal.rate_column", "", R, "table: the column of the value's time derivative"),
    k("signal.scale", "", T("1.0"), "table: factor that turns the columns into SI (0.001 for mm, 0.0174533 for deg)"),
    k("fluid.density", "kg/m3", R, "water density"),
    k("fluid.kinematic_viscosity", "m2/s", R, "0 skips the viscous term"),
    k("fluid.gravity", "m/s2", R, "along world -y"),
    k("fluid.fill_height", "m", R, "water depth above the inner bottom (0: empty tank, no particles)"),
    k("fluid.region_x", "m", Unset("whole length"), "[x0, x1] of the water block from the left wall"),
    k("fluid.region_z", "m", Unset("whole breadth"), "[z0, z1] of the water block from the back wall (3D only; rejected in 2D)"),
    k("fluid.side_walls", "", T("\"none\""), "2D only: the laminar shear of the front and back walls `tank.breadth` apart: `\"stokes_layer\"` (thin layers, sqrt(2 nu / omega) << breadth) or `\"channel\"` (the exact oscillating channel flow, any viscosity)"),
    k("fluid.side_wall_omega", "rad/s", Unset("the tank's first linear sloshing mode"), "frequency at which the side walls' shear is evaluated"),
    k("fluid.initial_pressure", "", T("\"hydrostatic\""), "a fresh run's pressure: `\"hydrostatic\"` (rho g depth) or `\"zero\"` (built up by the PPE alone)"),
    k("fluid.staggered_rows", "", T("0"), "the top this many rows of the water block (tank frame, from the fill height down) stacked staggered: every other row, from the second, shifted l0/2 along x, one particle fewer; 0 keeps the square lattice"),
    k("fluid.turbulence", "", T("\"none\""), "`\"sps\"`: the sub-particle-scale eddy viscosity nu_t = (Cs l0)^2 |S| (Gotoh et al. 2001) added to the viscous term"),
    k("fluid.sps_cs", "", Unset("0.1, the value of Gotoh et al. (2001)"), "Smagorinsky constant Cs of turbulence = \"sps\"; rejected without it"),
    k("numerics.dimension", "", R, "2 or 3"),
    k("numerics.l0", "m", R, "particle spacing"),
    k("numerics.dt_policy", "", R, "`\"fixed\"` (dt) or `\"cfl\"` (cfl l0 / max speed within [dt_min, dt_max])"),
    k("numerics.dt", "s", R, "the fixed step; with cfl the upper bound when dt_max is unset"),
    k("numerics.cfl", "", T("0.2"), "Courant number of dt_policy = \"cfl\""),
    k("numerics.dt_min", "s", T("1e-7"), "a step below it stops the run (dt collapse)"),
    k("numerics.dt_max", "s", Unset("dt"), "largest step of dt_policy = \"cfl\""),
    k("numerics.re_number_density", "l0", T("3.1"), "radius of number density, gradient and divergence"),
    k("numerics.re_laplacian", "l0", T("3.1"), "radius of the Laplacian (PPE, viscosity) and of the probes"),
    k("numerics.gamma", "", T("0.01"), "weight of the number-density term of the mixed PPE source"),
    k("numerics.density_speed", "m/s", Unset("gamma fixed"), "speed c_n of the density term: gamma = min(1, (c_n dt / l0)^2) at each step, so its stiffness gamma rho / dt^2 = rho c_n^2 / l0^2 does not follow the step; gamma not read"),
    k("numerics.surface_alpha", "|F0|", T("0.9"), "free surface: asymmetry |F| above alpha |F0|"),
    k("numerics.surface_beta", "n0", T("0.8"), "free surface without the asymmetry test: n below beta n0"),
    k("numerics.dry_walls", "", T("\"walls\""), "the wall particles above the water (no fluid within the Laplacian radius higher than l0/2 below them): `\"walls\"` (the PPE rows' Neumann condition, the extrapolated pressure clamped at 0 in the gradient) or `\"air\"` (P = 0 in the PPE rows, no pair in the gradient: docs/stability.md section 20)"),
    k("numerics.surface_walls", "", T("\"particles\""), "free surface: what the asymmetry sees at the walls: `\"particles\"` (the wall particles; the dry wall above the water hides the contact line) or `\"mirror\"` (the fluid neighbours and their images across the inner wall surfaces)"),
    k("numerics.sound_speed", "m/s", T("50.0"), "artificial sound speed of the PPE compressibility term"),
    k("numerics.gradient", "", T("\"koshizuka\""), "pressure gradient: `\"koshizuka\"` (P_j - P_min,i), `\"zhang_wan\"` (P_i + P_j), or with the corrective matrix `\"corrected_pmin\"`, `\"corrected\"` (P_j - P_i) and `\"corrected_interior\"` (P_j - P_i where neither a free-surface particle nor a wall is within re, P_j - P_min,i near them, P_min over the fluid beside the surface)"),
    k("numerics.wall_pmin_fraction", "", T("1.0"), "`\"corrected_interior\"` near a wall (not the surface): the share theta of the P_min repulsion kept, P_j - P_i + theta (P_i - P_min,i); 1 the P_min form, 0 the exact one"),
    k("numerics.surface_pmin_fraction", "", T("1.0"), "`\"corrected_interior\"` beside the free surface: the share theta of the P_min repulsion kept, P_j - P_i + theta (P_i - P_min,i) with P_min over the fluid; 1 the P_min form"),
    k("numerics.surface_pmin_ramp", "l0", Unset("the whole share out to re_number_density"), "`\"corrected_interior\"` beside the free surface: the share falls linearly from surface_pmin_fraction at this distance from the nearest surface particle to 0 at re_number_density"),
    k("numerics.surface_pressure", "", T("\"zero\""), "free-surface Dirichlet value: `\"zero\"` (the source scheme) or `\"half_spacing\"` (P = 0 at l0/2 outside the surface particles)"),
    k("numerics.wall_pressure", "", T("\"extrapolated\""), "`\"extrapolated\"` from the fluid (hydrostatic Neumann), `\"mirror\"` (the same centred on the wall particle's mirror point, over 1.5 l0: docs/stability.md) or `\"ppe\"` (walls solve the PPE)"),
    k("numerics.collision_distance", "l0", T("0.5"), "approaching particles closer than this collide (0: off)"),
    k("numerics.shifting", "", T("0.0"), "particle-shifting coefficient (0: off)"),
    k("numerics.shifting_model", "", T("\"none\""), "`\"none\"` or `\"lind\"`: Fickian shift after the corrector, no shift across the free surface, velocity Taylor-corrected (docs/stability.md)"),
    k("numerics.shifting_a", "", T("2.0"), "lind: A of D = A l0 |u| dt + A_floor l0^2"),
    k("numerics.shifting_floor", "", T("0.001"), "lind: A_floor, the velocity-independent part of D"),
    k("numerics.shifting_pressure", "", T("false"), "lind: correct the pressure to the shifted position, P + (grad P) . dr, as the velocity is"),
    k("numerics.collision_model", "", T("\"inelastic\""), "`\"inelastic\"` (collisions at collision_distance) or `\"dynamic_stabilization\"` (Tsuruta et al. 2013, pairs closer than ds_alpha l0)"),
    k("numerics.ds_alpha", "l0", T("0.8"), "dynamic_stabilization: l_DS, the spacing it restores"),
    k("numerics.ds_surface_alpha", "l0", Unset("ds_alpha"), "dynamic_stabilization: l_DS between two free-surface fluid particles, in (0, 1.2]; their Dirichlet pressure does not hold the top layer's spacing"),
    k("numerics.ds_walls", "", T("\"particles\""), "dynamic_stabilization at the walls: `\"particles\"` (the wall particles) or `\"mirror\"` (each fluid particle's image across the inner wall surface)"),
    k("numerics.max_retries", "", T("3"), "dt_policy = \"cfl\": a step in which a particle moves more than 0.5 l0 is taken again with half the dt, up to this many times (0: it stops the run)"),
    k("numerics.ppe_walls", "", T("\"homogeneous\""), "wall condition in the PPE rows beside walls that are not unknowns: `\"homogeneous\"` (dP/dn = 0), `\"hydrostatic\"` (the Neumann condition of the extrapolated wall pressure, in the frame of `wall_frame`), or `\"predicted\"` (hydrostatic, and the walls enter the source's divergence at u + dt (g - a), so their support of the weight is counted once)"),
    k("numerics.ppe_surface", "", T("\"cut\""), "PPE Laplacian where the free surface cuts its support: `\"cut\"` (the particles present: dP/dn = 0 beyond the surface) or `\"filled\"` (rows with a surface particle within re_laplacian count the missing share n0 - sum W as neighbours at P = 0)"),
    k("numerics.ppe_laplacian", "", T("\"standard\""), "PPE Laplacian weight: `\"standard\"` (W, Koshizuka & Oka) or `\"higher_order\"` (Khayyer & Gotoh's HL, W'' + (D - 3) W'/r, normalised on the lattice)"),
    k("numerics.ppe_source", "", T("\"mixed\""), "PPE source: `\"mixed\"` ((1 - gamma) divergence + gamma density term), `\"hs\"` (the same with Khayyer & Gotoh's higher-order source for the divergence) or `\"ecs\"` (HS with the error-compensating source; gamma not read)"),
    k("numerics.wall_frame", "", T("\"inertial\""), "Neumann condition of the extrapolated wall pressure: `\"inertial\"` (rho g . n) or `\"accelerating\"` (rho (g - a_wall) . n, the tank's rigid acceleration)"),
    k("numerics.skin", "l0", Unset("0.2 with the fixed step; 5 cfl (1.5 at cfl 0.3), within [0.2, 2], with the CFL step"), "Verlet skin: the lists hold the pairs within re_max + skin, kept while no particle can have moved half of it; it changes the cost, and on several ranks the rounding, not the result"),
    k("numerics.list_rebuild", "", T("\"skin\""), "`\"skin\"`: neighbour lists and ghosts kept over steps until a particle may have moved half the skin; `\"every_step\"`: rebuilt every step (to compare against)"),
    k("numerics.end_time", "s", R, "simulated end time"),
    k("output.directory", "path", R, "output directory, relative to the working directory (`--out` wins)"),
    k("output.snapshot_interval", "s", T("0.0"), "simulated time between particle snapshots (0: none)"),
    k("output.fields", "", Shown("[\"position\", \"velocity\", \"pressure\", \"number_density\", \"kind\", \"free_surface\", \"id\"]", "all seven"), "snapshot fields: position, kind and id always, and any of velocity, pressure, number_density, free_surface"),
    k("output.series_every", "steps", T("1"), "one series row every this many steps"),
    k("output.surge_front", "", T("false"), "add the `front_x` column (surge front from the left wall, m); the run then writes front.csv and front.png against Martin & Moyce (dam break: the column is the fluid region)"),
    k("output.checkpoint_interval", "s", T("0.0"), "simulated time between checkpoints (0: only when a run stops early: --max-steps, a signal, a failure)"),
    k("solver.ksp_type", "", T("\"cg\""), "PETSc KSP type (`-ksp_type` wins)"),
    k("solver.pc_type", "", T("\"jacobi\""), "PETSc PC type (`-pc_type` wins; `\"hypre\"` for BoomerAMG)"),
    k("solver.rtol", "", T("1e-8"), "relative tolerance of the PPE solve"),
    k("solver.max_iterations", "", T("500"), "PPE iteration limit"),
    k("solver.initial_guess", "", T("\"previous\""), "`\"previous\"` (last step's pressure) or `\"zero\"`"),
    k("solver.reuse_preconditioner", "solves", T("1"), "rebuild the preconditioner every this many solves (always when the unknowns change)"),
    k("domain.rebalance_threshold", "", T("0.05"), "rebalance the slabs when max/mean of the PPE unknowns per rank exceeds 1 + this"),
    k("domain.rebalance_every", "steps", T("10"), "check the imbalance every this many steps (0: never rebalance)"),
    k("domain.initial_cuts", "m", Unset("equal-width slabs"), "interior slab cuts from the left wall at the start, ranks - 1 increasing values (tests, studies)"),
    k("probes.name", "", R, "`[[probes]]`, one table per probe: the series column is `probe_<name>`"),
    k("probes.kind", "", R, "`\"pressure\"` (Pa) or `\"wave_gauge\"` (free-surface elevation, m)"),
    k("probes.frame", "", T("\"tank\""), "`\"tank\"`: moves with the tank; `\"fixed\"`: world coordinates"),
    k("probes.position", "m", R, "pressure: [x, y] (2D) or [x, y, z]; wave gauge: [x] (2D) or [x, z]"),
];

impl KeyDefault {
    /// The text of the table's default column.
    pub fn shown(&self) -> String {
        match self {
            KeyDefault::Required => "required".into(),
            KeyDefault::Toml(t) => format!("`{t}`"),
            KeyDefault::Shown(_, s) => (*s).into(),
            KeyDefault::Unset(s) => format!("unset: {s}"),
        }
    }
}

/// The Markdown table `mps-petsc keys` prints and docs/keys.md holds.
pub fn markdown_table() -> String {
    let mut s = String::from("| key | unit | default | meaning |\n|---|---|---|---|\n");
    // A '|' inside a cell (|F0|) must be escaped, or it splits the cell.
    let cell = |t: &str| t.replace('|', "\\|");
    for key in KEYS {
        s.push_str(&format!(
            "| `{}` | {} | {} | {} |\n",
            key.path,
            cell(key.unit),
            cell(&key.default.shown()),
            cell(key.meaning)
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::case::Case;
    use std::collections::BTreeSet;
    use std::path::Path;

    /// Required keys only (plus the sections needed to reach the others).
    const MINIMAL_FIXED: &str = r#"
[tank]
length = 0.9
height = 0.5
breadth = 0.062
[motion]
mode = "fixed"
[fluid]
density = 998.0
kinematic_viscosity = 1e-6
gravity = 9.81
fill_height = 0.1
[numerics]
dimension = 2
l0 = 0.01
dt_policy = "fixed"
dt = 1e-3
end_time = 0.1
[output]
directory = "out/x"
[[probes]]
name = "p"
kind = "pressure"
position = [0.1, 0.05]
"#;

    const MINIMAL_COUPLED: &str = r#"
[tank]
length = 0.9
height = 0.5
breadth = 0.062
[motion]
mode = "coupled"
[roll]
inertia = 26.9
static_moment = -29.2
slider_mass = 4.0
friction_moment = 0.5
linear_damping = 0.1
[roll.slider]
kind = "sine"
amplitude = 0.1
omega = 3.26
[fluid]
density = 998.0
kinematic_viscosity = 1e-6
gravity = 9.81
fill_height = 0.1
[numerics]
dimension = 2
l0 = 0.01
dt_policy = "fixed"
dt = 1e-3
end_time = 0.1
[output]
directory = "out/x"
"#;

    const MINIMAL_TABLE: &str = r#"
[tank]
length = 0.9
height = 0.5
breadth = 0.062
[motion]
mode = "prescribed"
[motion.prescribed]
kind = "table"
file = "data/tc9_a100_water_empty.csv"
time_column = "t_s"
value_column = "roll_water_deg"
rate_column = "roll_water_deg"
[fluid]
density = 998.0
kinematic_viscosity = 1e-6
gravity = 9.81
fill_height = 0.1
[numerics]
dimension = 2
l0 = 0.01
dt_policy = "fixed"
dt = 1e-3
end_time = 0.1
[output]
directory = "out/x"
"#;

    fn cases_dir() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("cases")
    }

    fn parse(text: &str) -> Result<Case, String> {
        Case::from_str_with(text, "keys.toml", &cases_dir(), &[]).map_err(|e| e.to_string())
    }

    fn table_of(text: &str) -> toml::Table {
        toml::from_str(text).unwrap()
    }

    fn to_text(t: &toml::Table) -> String {
        toml::to_string(t).unwrap()
    }

    /// The sub-table at a dotted path (`probes` means its first entry).
    fn sub<'a>(t: &'a mut toml::Table, path: &str) -> &'a mut toml::Table {
        let mut cur = t;
        for part in path.split('.').filter(|p| !p.is_empty()) {
            let v = cur.get_mut(part).unwrap_or_else(|| panic!("no {part}"));
            cur = match v {
                toml::Value::Array(a) => a[0].as_table_mut().unwrap(),
                v => v.as_table_mut().unwrap(),
            };
        }
        cur
    }

    /// The keys serde accepts at `path`: an unknown key there is rejected with the list of valid ones.
    fn accepted(base: &str, path: &str) -> BTreeSet<String> {
        let mut t = table_of(base);
        sub(&mut t, path).insert("zz_not_a_key".into(), toml::Value::Integer(1));
        let e = parse(&to_text(&t)).unwrap_err();
        let list = e
            .split_once("expected")
            .unwrap_or_else(|| panic!("no key list in {e}"))
            .1
            .lines()
            .next()
            .unwrap_or("");
        let set: BTreeSet<String> = list
            .split('`')
            .skip(1)
            .step_by(2)
            .map(String::from)
            .collect();
        assert!(!set.is_empty(), "{e}");
        set
    }

    fn documented(prefix: &str) -> BTreeSet<String> {
        KEYS.iter()
            .filter_map(|k| k.path.strip_prefix(prefix))
            .filter(|rest| !rest.contains('.'))
            .map(String::from)
            .collect()
    }

    #[test]
    fn every_accepted_key_is_documented_and_nothing_else() {
        let sections = [
            (MINIMAL_FIXED, "tank"),
            (MINIMAL_FIXED, "motion"),
            (MINIMAL_COUPLED, "roll"),
            (MINIMAL_FIXED, "fluid"),
            (MINIMAL_FIXED, "numerics"),
            (MINIMAL_FIXED, "output"),
            (MINIMAL_FIXED, "probes"),
        ];
        let with = |section: &str| {
            let mut t = table_of(MINIMAL_FIXED);
            t.insert(section.into(), toml::Value::Table(toml::Table::new()));
            to_text(&t)
        };
        let (with_solver, with_domain) = (with("solver"), with("domain"));
        for (base, section) in sections.iter().copied().chain([
            (with_solver.as_str(), "solver"),
            (with_domain.as_str(), "domain"),
        ]) {
            assert_eq!(
                accepted(base, section),
                documented(&format!("{section}.")),
                "[{section}]"
            );
        }
        // Top level: `title` and the sections.
        let top: BTreeSet<String> = documented("")
            .into_iter()
            .chain(
                KEYS.iter()
                    .filter_map(|k| k.path.split_once('.'))
                    .map(|(s, _)| s.to_string())
                    .filter(|s| s != "signal"),
            )
            .collect();
        assert_eq!(accepted(MINIMAL_FIXED, ""), top, "top level");
        // Signals: the sine and table keys plus the `kind` tag.
        let mut signal = accepted(MINIMAL_COUPLED, "roll.slider");
        signal.extend(accepted(MINIMAL_TABLE, "motion.prescribed"));
        signal.insert("kind".into());
        assert_eq!(signal, documented("signal."), "signals");
    }

    /// Looks a documented path up in a parsed case serialized back to TOML.
    fn lookup<'a>(v: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
        let mut cur = v;
        for part in path.split('.') {
            cur = match cur {
                toml::Value::Array(a) => a.first()?.get(part)?,
                _ => cur.get(part)?,
            };
        }
        Some(cur)
    }

    fn same(a: &toml::Value, b: &toml::Value) -> bool {
        match (a, b) {
            (toml::Value::Float(_) | toml::Value::Integer(_), _) => {
                let f = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
                f(a) == f(b)
            }
            _ => a == b,
        }
    }

    #[test]
    fn defaults_and_required_keys_match_the_schema() {
        let fixed = toml::Value::try_from(parse(MINIMAL_FIXED).unwrap()).unwrap();
        let coupled = toml::Value::try_from(parse(MINIMAL_COUPLED).unwrap()).unwrap();
        let table = toml::Value::try_from(parse(MINIMAL_TABLE).unwrap()).unwrap();
        let sine_keys = ["amplitude", "omega", "phase"];
        for key in KEYS {
            // Which minimal case holds the key, and under which path.
            let (case, base, path) = if let Some(rest) = key.path.strip_prefix("signal.") {
                if rest == "kind" || sine_keys.contains(&rest) {
                    (&coupled, MINIMAL_COUPLED, format!("roll.slider.{rest}"))
                } else {
                    (&table, MINIMAL_TABLE, format!("motion.prescribed.{rest}"))
                }
            } else if key.path.starts_with("roll.") {
                (&coupled, MINIMAL_COUPLED, key.path.to_string())
            } else {
                (&fixed, MINIMAL_FIXED, key.path.to_string())
            };
            match key.default {
                KeyDefault::Required => {
                    // Present in the minimal case, and leaving it out is an error naming it.
                    let (section, name) = path.rsplit_once('.').unwrap_or(("", &path));
                    let mut t = table_of(base);
                    assert!(
                        sub(&mut t, section).remove(name).is_some(),
                        "{}: required but not in the minimal case",
                        key.path
                    );
                    let e = parse(&to_text(&t)).expect_err(key.path);
                    assert!(
                        e.contains(name),
                        "{}: the error does not name it: {e}",
                        key.path
                    );
                }
                KeyDefault::Toml(lit) | KeyDefault::Shown(lit, _) => {
                    let want: toml::Value = table_of(&format!("v = {lit}"))["v"].clone();
                    let got = lookup(case, &path)
                        .unwrap_or_else(|| panic!("{}: no value after parsing", key.path));
                    assert!(
                        same(got, &want),
                        "{}: documented default {lit}, schema gives {got}",
                        key.path
                    );
                }
                KeyDefault::Unset(_) => {
                    assert!(
                        lookup(case, &path).is_none(),
                        "{}: documented as unset by default",
                        key.path
                    );
                }
            }
        }
    }

    #[test]
    fn docs_keys_holds_the_generated_table() {
        let readme = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("docs")
                .join("keys.md"),
        )
        .unwrap();
        assert!(
            readme.contains(&markdown_table()),
            "docs/keys.md's case key table differs from `mps-petsc keys`: paste its output into docs/keys.md"
        );
    }
}
