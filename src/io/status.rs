//! `status.toml`: what state a run's output directory is in. Rank 0 rewrites it atomically (temp +
//! rename) when a run starts, and when it finishes, stops or fails, so a reader never mistakes the
//! output of a killed or failed run for a finished one: only `state = "complete"` means the run reached
//! its end time.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{io_err, tmp_path, IoError, Result};

/// Name of the status file inside the output directory.
pub const STATUS_NAME: &str = "status.toml";

/// The run's state: "running", "complete" (end time reached), "stopped" (--max-steps), "interrupted"
/// (a signal; a checkpoint was written) or "failed" (the message says why and what was kept).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunStatus {
    pub state: String,
    pub step: u64,
    pub time: f64,
    #[serde(default)]
    pub message: String,
    /// The last checkpoint written, if any (a path).
    #[serde(default)]
    pub checkpoint: String,
}

/// Writes `dir/status.toml` through a temporary file and a rename.
pub fn write_status(dir: &Path, status: &RunStatus) -> Result<()> {
    let path = dir.join(STATUS_NAME);
    let text = toml::to_string(status).map_err(|e| IoError::Invalid {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    let tmp = tmp_path(&path);
    let body = format!("# mps-petsc run status, rewritten atomically by rank 0\n{text}");
    std::fs::write(&tmp, body).map_err(io_err(&tmp))?;
    std::fs::rename(&tmp, &path).map_err(io_err(&path))
}

/// Reads `dir/status.toml`.
pub fn read_status(dir: &Path) -> Result<RunStatus> {
    let path = dir.join(STATUS_NAME);
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    toml::from_str(&text).map_err(|e| IoError::Invalid {
        path,
        reason: e.to_string(),
    })
}
