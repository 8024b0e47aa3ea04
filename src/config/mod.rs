//! The case file: its schema (serde, unknown keys refused), its validation with errors that name the file
//! and the key, the estimate of its particle count and memory (a case too big for the machine is
//! refused), and the generated key table. No MPI or PETSc here, so a case is checked before either
//! starts.
pub mod case;
pub mod domain;
pub mod footprint;
pub mod keys;
pub mod probes;
pub mod schemes;
mod validate;

/// A small valid case for unit tests: a fixed 2D tank, 1 cm spacing, 0.1 s.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::case::{Case, CaseError};
    use std::path::Path;

    const MINIMAL_2D_FIXED: &str = r#"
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
"#;

    /// The minimal case with `extra` sections appended and `--set` `overrides`.
    pub fn load(extra: &str, overrides: &[&str]) -> Result<Case, CaseError> {
        let text = format!("{MINIMAL_2D_FIXED}\n{extra}");
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Case::from_str_with(&text, "probe.toml", Path::new("."), &o)
    }
}
