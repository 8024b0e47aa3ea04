//! XDMF 3 index of the snapshot files, so ParaView (and VisIt) can open the
//! whole time sequence as one dataset.

use std::fmt::Write as _;
use std::path::Path;

use super::{io_err, tmp_path, IoError, Result};

/// Name of the index file inside the output directory.
pub const XDMF_NAME: &str = "particles.xdmf";

/// One snapshot in the index. `file_name` is relative to the XDMF file's
/// directory so the output folder can be moved as a whole.
#[derive(Debug, Clone, PartialEq)]
pub struct XdmfEntry {
    pub file_name: String,
    pub time_s: f64,
    pub n_particles: u64,
    pub dim: usize,
    /// The snapshot holds the SPS eddy viscosity (`fluid.turbulence = "sps"`).
    pub eddy_viscosity: bool,
    /// Fields the snapshot leaves out (`output.fields`): velocity, pressure, number_density or
    /// free_surface.
    pub omitted: Vec<String>,
}

/// Escapes the characters that are special in XML text and attributes.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            _ => out.push(c),
        }
    }
    out
}

/// Per-particle attributes: (dataset, XDMF AttributeType, NumberType,
/// Precision, is a vector of `dim` components).
const ATTRIBUTES: [(&str, &str, &str, u8, bool); 6] = [
    ("velocity", "Vector", "Float", 8, true),
    ("pressure", "Scalar", "Float", 8, false),
    ("number_density", "Scalar", "Float", 8, false),
    ("kind", "Scalar", "UChar", 1, false),
    ("free_surface", "Scalar", "UChar", 1, false),
    // Stored as i64: ParaView's XDMF2 reader (5.11) reads any UInt as 32-bit unsigned; Int 8 is a 64-bit long.
    ("id", "Scalar", "Int", 8, false),
];

/// Builds the XDMF document text.
pub fn xdmf_text(path: &Path, entries: &[XdmfEntry]) -> Result<String> {
    xdmf_text_status(path, entries, true)
}

/// The XDMF text with an `<Information Name="complete">` element: 0 while the run goes (the index is
/// rewritten after every snapshot, so a killed run leaves one listing every finished snapshot) and
/// after a failure or an interruption, 1 when the run is done.
pub fn xdmf_text_status(path: &Path, entries: &[XdmfEntry], complete: bool) -> Result<String> {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" ?>\n");
    s.push_str("<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n");
    s.push_str("<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n");
    s.push_str("  <Domain>\n");
    let _ = writeln!(
        s,
        "    <Information Name=\"complete\" Value=\"{}\"/>",
        u8::from(complete)
    );
    s.push_str(
        "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n",
    );
    for (i, e) in entries.iter().enumerate() {
        let geometry = match e.dim {
            2 => "XY",
            3 => "XYZ",
            d => {
                return Err(IoError::Invalid {
                    path: path.to_path_buf(),
                    reason: format!("entry {i} ({}) has dim {d}; XDMF needs 2 or 3", e.file_name),
                })
            }
        };
        if !e.time_s.is_finite() {
            return Err(IoError::Invalid {
                path: path.to_path_buf(),
                reason: format!("entry {i} ({}) has non-finite time", e.file_name),
            });
        }
        let file = xml_escape(&e.file_name);
        let n = e.n_particles;
        let d = e.dim;
        // `write!` into a String cannot fail; the results are ignored.
        let _ = writeln!(s, "      <Grid Name=\"step_{i}\" GridType=\"Uniform\">");
        let _ = writeln!(s, "        <Time Value=\"{}\"/>", e.time_s);
        let _ = writeln!(
            s,
            "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"{n}\" NodesPerElement=\"1\"/>"
        );
        let _ = writeln!(s, "        <Geometry GeometryType=\"{geometry}\">");
        let _ = writeln!(
            s,
            "          <DataItem Dimensions=\"{n} {d}\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">{file}:/position</DataItem>"
        );
        s.push_str("        </Geometry>\n");
        let eddy = e
            .eddy_viscosity
            .then_some(("eddy_viscosity", "Scalar", "Float", 8, false));
        let held = ATTRIBUTES
            .into_iter()
            .filter(|a| !e.omitted.iter().any(|o| o == a.0));
        for (name, kind, number, precision, vector) in held.chain(eddy) {
            let dims = if vector {
                format!("{n} {d}")
            } else {
                n.to_string()
            };
            let _ = writeln!(
                s,
                "        <Attribute Name=\"{name}\" AttributeType=\"{kind}\" Center=\"Node\">"
            );
            let _ = writeln!(
                s,
                "          <DataItem Dimensions=\"{dims}\" NumberType=\"{number}\" Precision=\"{precision}\" Format=\"HDF\">{file}:/{name}</DataItem>"
            );
            s.push_str("        </Attribute>\n");
        }
        s.push_str("      </Grid>\n");
    }
    s.push_str("    </Grid>\n  </Domain>\n</Xdmf>\n");
    Ok(s)
}

/// Writes `dir/particles.xdmf` through a temporary file and a rename, so a
/// viewer polling the file never sees it half written.
pub fn write_xdmf(dir: &Path, entries: &[XdmfEntry]) -> Result<()> {
    write_xdmf_status(dir, entries, true)
}

/// [`write_xdmf`] with the completion flag of [`xdmf_text_status`].
pub fn write_xdmf_status(dir: &Path, entries: &[XdmfEntry], complete: bool) -> Result<()> {
    let path = dir.join(XDMF_NAME);
    let text = xdmf_text_status(&path, entries, complete)?;
    let tmp = tmp_path(&path);
    std::fs::write(&tmp, text).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io_err(&path))
}
