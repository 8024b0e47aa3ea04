//! The size of a case before anything is allocated: how many particles the lattice generator
//! (`particles::build_lattice`) will make, and about how much memory the run will hold for them, so
//! that a spacing too fine for the machine is refused with a message instead of an out-of-memory kill.
//!
//! The count follows the generator's lattice exactly for a level start (a heeled start fills the same
//! number of lattice cells to a tilted level, so the fluid count is the same to within a row). The
//! memory is the sum of what the step keeps per particle:
//! - every particle (fluid, wall, dummy): its storage (positions, velocities, body positions, pressure,
//!   kind, id), the step's per-particle fields, and the copy kept to fall back on after a failed step;
//! - every particle near the water (the fluid and the boundary layers around it; far walls are left out
//!   of the lists and the PPE): its neighbour list within `re_max + skin`, the weighted pairs within the
//!   number-density radius, and its PPE row within the Laplacian radius, held once by mps-petsc and once
//!   by PETSc's matrix;
//! - a fixed part for MPI, PETSc and HDF5.
//!
//! The estimate is for the whole run; on one machine the ranks share its memory, so it is compared with
//! the memory available on this machine.

use super::case::Case;

/// Bytes of per-particle storage that every particle holds: `Particles` (3 vectors of 24 B, pressure,
/// kind, id: 89 B), the step's per-particle fields (number density, flags, asymmetry, Dirichlet value,
/// PPE index, three velocity fields, solution: 119 B) and the driver's copy of the last good state (89 B).
const STORAGE_BYTES: f64 = 89.0 + 119.0 + 89.0;
/// Bytes per neighbour-list entry (u32 index).
const LIST_ENTRY_BYTES: f64 = 4.0;
/// Bytes per weighted pair within the number-density radius (u32 index + f64 weight).
const PAIR_BYTES: f64 = 12.0;
/// Bytes per PPE matrix entry: column index and value in mps-petsc's rows (4 + 8) and again in PETSc's
/// AIJ matrix.
const PPE_ENTRY_BYTES: f64 = 2.0 * 12.0;
/// MPI, PETSc and HDF5 libraries and their buffers (an empty-tank run peaks at about 47 MB).
const FIXED_BYTES: f64 = 50.0e6;
/// Memory assumed available when /proc/meminfo cannot be read.
pub const FALLBACK_AVAILABLE_BYTES: f64 = 16.0 * GIB;
const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

/// Particle counts and memory of a case, all as f64 so that an absurd spacing cannot overflow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    pub fluid: f64,
    /// Wall and dummy layers together.
    pub boundary: f64,
    /// Fluid plus the boundary particles within the boundary-layer depth of the water: the particles
    /// that get neighbour lists and PPE rows.
    pub active: f64,
    /// Estimated peak memory of the run, bytes.
    pub bytes: f64,
}

impl Footprint {
    pub fn particles(&self) -> f64 {
        self.fluid + self.boundary
    }
}

/// Lattice cells `i` in `0..n` whose centre `(i + 1/2) l0` lies strictly inside `(a, b)`.
fn cells_between(a: f64, b: f64, l0: f64, n: f64) -> f64 {
    let first = ((a / l0 - 0.5).floor() + 1.0).max(0.0);
    let last = ((b / l0 - 0.5).ceil() - 1.0).min(n - 1.0);
    (last - first + 1.0).max(0.0)
}

/// Lattice neighbours within `r` spacings of a particle (the lattice's density times the ball's
/// volume), in `dim` dimensions.
fn neighbours_within(r: f64, dim: usize) -> f64 {
    if dim == 3 {
        4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
    } else {
        std::f64::consts::PI * r * r
    }
}

/// The counts and memory of a validated case (positive l0, radii above 1). An empty tank makes no
/// particles.
pub fn estimate(case: &Case) -> Footprint {
    if !case.has_fluid() {
        return Footprint {
            fluid: 0.0,
            boundary: 0.0,
            active: 0.0,
            bytes: FIXED_BYTES,
        };
    }
    let dim = case.dimension();
    let n = &case.numerics;
    let l0 = n.l0;
    let t = &case.tank;
    let re_max = n.re_laplacian.max(n.re_number_density);
    let layers = BoundaryLayers::for_radii(n.re_number_density, re_max);
    let nl = (layers.wall + layers.dummy) as f64;
    // The generator's lattice: round(side / l0) cells per side, z only in 3D.
    let nx = (t.length / l0).round();
    let ny = (t.height / l0).round();
    let nz = if dim == 3 {
        (t.breadth / l0).round()
    } else {
        1.0
    };
    let [x0, x1] = case.fluid_region_x();
    let fx = cells_between(x0, x1.min(nx * l0), l0, nx);
    let fy = cells_between(0.0, case.fluid.fill_height.min(t.height), l0, ny);
    let fz = if dim == 3 {
        let [z0, z1] = case.fluid.region_z.unwrap_or([0.0, nz * l0]);
        cells_between(z0, z1, l0, nz)
    } else {
        1.0
    };
    // Each shifted row of a staggered start holds one particle fewer (particles::build_lattice).
    let shifted_rows = (case.fluid.staggered_rows / 2) as f64;
    let fluid = (fx * fy - shifted_rows.min(fy)) * fz;
    // Boundary: the box grown by nl layers on every side (and over the top with a lid) minus the inner box.
    let rows = ny + nl + if t.lid { nl } else { 0.0 };
    let (outer, inner) = if dim == 3 {
        ((nx + 2.0 * nl) * rows * (nz + 2.0 * nl), nx * ny * nz)
    } else {
        ((nx + 2.0 * nl) * rows, nx * ny)
    };
    let boundary = outer - inner;
    // The layers around the water: below it and beside it (the free surface has none above it).
    let shell = if dim == 3 {
        (fx + 2.0 * nl) * (fy + nl) * (fz + 2.0 * nl) - fluid
    } else {
        (fx + 2.0 * nl) * (fy + nl) - fluid
    };
    let active = fluid + shell.min(boundary);
    let skin = n.skin();
    let per_active = LIST_ENTRY_BYTES * neighbours_within(re_max + skin, dim)
        + PAIR_BYTES * neighbours_within(n.re_number_density, dim)
        + PPE_ENTRY_BYTES * (neighbours_within(n.re_laplacian, dim) + 1.0);
    let bytes = FIXED_BYTES + STORAGE_BYTES * (fluid + boundary) + per_active * active;
    Footprint {
        fluid,
        boundary,
        active,
        bytes,
    }
}

/// Memory available for a new run, bytes, and where the figure comes from: MemAvailable in
/// /proc/meminfo, or [`FALLBACK_AVAILABLE_BYTES`] where that cannot be read.
pub fn available_memory() -> (f64, &'static str) {
    let from_proc = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| mem_available(&text));
    match from_proc {
        Some(b) => (b, "MemAvailable in /proc/meminfo"),
        None => (
            FALLBACK_AVAILABLE_BYTES,
            "assumed: /proc/meminfo unreadable",
        ),
    }
}

/// MemAvailable of a /proc/meminfo text, bytes.
fn mem_available(meminfo: &str) -> Option<f64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let value: f64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") => Some(value * 1024.0),
        None => Some(value),
        Some(_) => None,
    }
}

/// Bytes in binary units (KiB ... EiB), scientific beyond.
pub fn human_bytes(b: f64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = b;
    for unit in UNITS {
        if v < 1024.0 {
            return format!("{v:.1} {unit}");
        }
        v /= 1024.0;
    }
    format!("{b:.2e} bytes")
}

/// A count, exact when small, in scientific notation when large.
pub fn human_count(n: f64) -> String {
    if n < 1e9 {
        format!("{n:.0}")
    } else {
        format!("{n:.2e}")
    }
}

/// Layer counts of the boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoundaryLayers {
    /// Layers that carry pressure: enough for the gradient support of a fluid particle at l0/2 from the wall.
    pub wall: usize,
    /// Layers behind them that only complete the number density, up to the largest radius.
    pub dummy: usize,
}

impl BoundaryLayers {
    /// Wall layers sit at (k + 1/2) l0 behind the wall surface. A fluid particle at l0/2 from the surface
    /// sees re - l0/2 past it, so `ceil(re/l0 - 1/2)` layers cover the gradient support and `ceil(re_max/l0)`
    /// the largest support.
    pub fn for_radii(re_nd_over_l0: f64, re_max_over_l0: f64) -> BoundaryLayers {
        let wall = ((re_nd_over_l0 - 0.5 - 1e-9).ceil() as usize).max(1);
        let total = ((re_max_over_l0 - 1e-9).ceil() as usize).max(wall);
        BoundaryLayers {
            wall,
            dummy: total - wall,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn case(file: &str, set: &[&str]) -> Case {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cases")
            .join(file);
        Case::load(&path, &set).unwrap()
    }

    #[test]
    fn an_absurd_spacing_stays_finite_and_enormous() {
        // Set after loading: validation refuses this case.
        let mut c = case("antiroll.toml", &[]);
        c.numerics.l0 = 1e-7;
        let f = estimate(&c);
        assert!(f.bytes.is_finite() && f.bytes > 1e20, "{f:?}");
        // The fluid block alone: 9e6 x 9.2e5 x 6.2e5 cells.
        assert!((f.fluid / 5.1336e18 - 1.0).abs() < 1e-3, "{f:?}");
    }

    #[test]
    fn meminfo_is_read_in_kib() {
        let text = "MemTotal:       24683532 kB\nMemFree:  1 kB\nMemAvailable:   23282204 kB\n";
        assert_eq!(mem_available(text), Some(23282204.0 * 1024.0));
        assert_eq!(mem_available("MemTotal: 5 kB\n"), None);
        assert_eq!(human_bytes(1536.0), "1.5 KiB");
        assert_eq!(human_bytes(3.0 * GIB), "3.0 GiB");
    }
}
