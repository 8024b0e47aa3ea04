//! `[[probes]]`: pressure probes and wave gauges as the case file gives them, and their validation with
//! the rest of the case. `io::probes` evaluates them during a run (see there for what each measures).

use crate::base::geometry::Vec3;
use crate::config::case::{Case, CaseError};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeKind {
    /// Fluid pressure at a point, Pa.
    Pressure,
    /// Free-surface elevation at a horizontal position, m.
    WaveGauge,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProbeFrame {
    /// Tank (body) coordinates: the probe moves with the tank.
    Tank,
    /// World coordinates: the probe stays put while the tank rolls.
    Fixed,
}

fn default_frame() -> ProbeFrame {
    ProbeFrame::Tank
}

/// One `[[probes]]` entry.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// Column suffix: the series column is `probe_<name>`.
    pub name: String,
    pub kind: ProbeKind,
    #[serde(default = "default_frame")]
    pub frame: ProbeFrame,
    /// m. Pressure: [x, y] in 2D, [x, y, z] in 3D. Wave gauge: [x] in 2D, [x, z] in 3D.
    pub position: Vec<f64>,
}

impl ProbeSpec {
    pub fn column(&self) -> String {
        format!("probe_{}", self.name)
    }

    /// The position as a 3-vector of the probe's frame (y = 0 for a gauge, z = 0 in 2D).
    pub fn point(&self, dim: usize) -> Vec3 {
        let p = &self.position;
        match (self.kind, dim) {
            (ProbeKind::Pressure, 2) => Vec3::new(p[0], p[1], 0.0),
            (ProbeKind::Pressure, _) => Vec3::new(p[0], p[1], p[2]),
            (ProbeKind::WaveGauge, 2) => Vec3::new(p[0], 0.0, 0.0),
            (ProbeKind::WaveGauge, _) => Vec3::new(p[0], 0.0, p[1]),
        }
    }
}

/// Checks every `[[probes]]` entry of a parsed case: names, components, inside the tank.
pub fn validate(case: &Case) -> Result<(), CaseError> {
    let dim = case.dimension();
    let t = &case.tank;
    for (k, p) in case.probes.iter().enumerate() {
        let bad = |field: &str, reason: String| CaseError::Invalid {
            file: case.file.clone(),
            key: format!("probes[{k}].{field}"),
            reason,
        };
        if p.name.is_empty()
            || !p
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(bad(
                "name",
                format!(
                    "{:?} must be non-empty and hold only ASCII letters, digits, '_' and '-' (it names the series column probe_<name>)",
                    p.name
                ),
            ));
        }
        if let Some(first) = case.probes[..k].iter().position(|q| q.name == p.name) {
            return Err(bad(
                "name",
                format!("{:?} is already used by probes[{first}]", p.name),
            ));
        }
        let (want, form) = match (p.kind, dim) {
            (ProbeKind::Pressure, 2) => (2, "[x, y]"),
            (ProbeKind::Pressure, _) => (3, "[x, y, z]"),
            (ProbeKind::WaveGauge, 2) => (1, "[x] (the gauge measures along the vertical)"),
            (ProbeKind::WaveGauge, _) => (2, "[x, z] (the gauge measures along the vertical)"),
        };
        let kind = match p.kind {
            ProbeKind::Pressure => "pressure probe",
            ProbeKind::WaveGauge => "wave gauge",
        };
        if p.position.len() != want {
            return Err(bad(
                "position",
                format!(
                    "probe {:?}: a {kind} in a {dim}D case takes {form}, got {} component(s)",
                    p.name,
                    p.position.len()
                ),
            ));
        }
        if let Some(v) = p.position.iter().find(|v| !v.is_finite()) {
            return Err(bad(
                "position",
                format!("probe {:?}: {v} is not finite", p.name),
            ));
        }
        // Fixed-frame probes are checked against the tank at rest (world = tank frame at zero roll).
        let axes: Vec<(&str, f64)> = match (p.kind, dim) {
            (ProbeKind::Pressure, 2) => vec![("x", t.length), ("y", t.height)],
            (ProbeKind::Pressure, _) => vec![("x", t.length), ("y", t.height), ("z", t.breadth)],
            (ProbeKind::WaveGauge, 2) => vec![("x", t.length)],
            (ProbeKind::WaveGauge, _) => vec![("x", t.length), ("z", t.breadth)],
        };
        for ((axis, len), v) in axes.iter().zip(&p.position) {
            if !(0.0..=*len).contains(v) {
                return Err(bad(
                    "position",
                    format!(
                        "probe {:?}: {axis} = {v} m is outside the tank (0..{len} m{})",
                        p.name,
                        if p.frame == ProbeFrame::Fixed {
                            ", checked at zero roll"
                        } else {
                            ""
                        }
                    ),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::config::fixtures::load;

    fn err(probes: &str, overrides: &[&str]) -> String {
        load(probes, overrides).unwrap_err().to_string()
    }

    #[test]
    fn bad_probes_are_rejected_with_the_key_and_reason() {
        let one = |kind: &str, pos: &str| {
            format!("[[probes]]\nname = \"a\"\nkind = \"{kind}\"\nposition = {pos}\n")
        };
        let e = err(&one("thermometer", "[0.1, 0.1]"), &[]);
        assert!(e.contains("thermometer") && e.contains("wave_gauge"), "{e}");
        let e = err(&one("pressure", "[0.1, 0.1, 0.01]"), &[]);
        assert!(
            e.contains("probes[0].position") && e.contains("2D") && e.contains("[x, y]"),
            "{e}"
        );
        let e = err(&one("wave_gauge", "[0.1, 0.1]"), &[]);
        assert!(e.contains("probes[0].position") && e.contains("[x]"), "{e}");
        let e = err(&one("pressure", "[0.95, 0.1]"), &[]);
        assert!(
            e.contains("outside the tank") && e.contains("x = 0.95"),
            "{e}"
        );
        let e = err(&one("pressure", "[0.1, -0.01]"), &[]);
        assert!(e.contains("y = -0.01"), "{e}");
        let dup = format!(
            "{}{}",
            one("pressure", "[0.1, 0.1]"),
            one("wave_gauge", "[0.2]")
        );
        let e = err(&dup, &[]);
        assert!(
            e.contains("probes[1].name") && e.contains("already used"),
            "{e}"
        );
        let e = err(
            "[[probes]]\nname = \"a b\"\nkind = \"pressure\"\nposition = [0.1, 0.1]\n",
            &[],
        );
        assert!(e.contains("probes[0].name"), "{e}");
        let e = err(
            "[[probes]]\nname = \"a\"\nkind = \"pressure\"\nposition = [0.1, 0.1]\nheight = 1\n",
            &[],
        );
        assert!(e.contains("height") && e.contains("position"), "{e}");
        let e = err(
            "[[probes]]\nname = \"a\"\nkind = \"pressure\"\nframe = \"ship\"\nposition = [0.1, 0.1]\n",
            &[],
        );
        assert!(e.contains("ship") && e.contains("fixed"), "{e}");
        // 3D: a gauge takes [x, z].
        let e = err(
            &one("wave_gauge", "[0.1]"),
            &["numerics.dimension=3", "tank.breadth=0.05"],
        );
        assert!(e.contains("[x, z]") && e.contains("3D"), "{e}");
    }
}
