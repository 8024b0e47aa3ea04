//! Per-step scalar time series (energy, time step, particle count, ...),
//! written by rank 0 only.
//!
//! The CSV is appended while the run goes so a user can watch progress (and
//! keeps what was computed if the run dies); the HDF5 copy is written once at
//! the end, atomically, for analysis tools.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;

use super::{h5_err, io_err, tmp_path, IoError, Result};

/// Rows between two CSV flushes: bounds what a crash can lose without
/// paying a system call per step.
pub const FLUSH_EVERY: usize = 16;

/// Name of the CSV file inside the output directory.
pub const CSV_NAME: &str = "series.csv";
/// Name of the HDF5 file inside the output directory.
pub const H5_NAME: &str = "series.h5";
/// Group holding one dataset per column in `series.h5`.
pub const H5_GROUP: &str = "series";

/// Writer of the scalar time series. Only rank 0 creates one.
#[derive(Debug)]
pub struct SeriesWriter {
    csv_path: PathBuf,
    h5_path: PathBuf,
    columns: Vec<String>,
    /// Column-major copy of everything pushed, for the HDF5 file.
    data: Vec<Vec<f64>>,
    csv: BufWriter<File>,
    unflushed: usize,
}

/// Rejects names that would break the CSV header or an HDF5 link name.
fn validate_columns(path: &Path, columns: &[String]) -> Result<()> {
    let invalid = |reason: String| IoError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    if columns.is_empty() {
        return Err(invalid("no columns given".into()));
    }
    for (i, c) in columns.iter().enumerate() {
        if c.is_empty() {
            return Err(invalid(format!("column {i} has an empty name")));
        }
        if c == "."
            || c.chars()
                .any(|ch| matches!(ch, ',' | '/' | '"') || ch.is_control())
        {
            return Err(invalid(format!(
                "column name {c:?} must not be \".\" nor contain ',', '/', '\"' or control characters"
            )));
        }
        if columns[..i].contains(c) {
            return Err(invalid(format!("column name {c:?} is repeated")));
        }
    }
    Ok(())
}

impl SeriesWriter {
    /// Creates `dir/series.csv` (truncating an old one) and writes the header.
    pub fn create(dir: &Path, columns: Vec<String>) -> Result<SeriesWriter> {
        let csv_path = dir.join(CSV_NAME);
        validate_columns(&csv_path, &columns)?;
        let file = File::create(&csv_path).map_err(io_err(&csv_path))?;
        let mut csv = BufWriter::new(file);
        writeln!(csv, "{}", columns.join(",")).map_err(io_err(&csv_path))?;
        // The header is flushed at once so an empty run still shows its columns.
        csv.flush().map_err(io_err(&csv_path))?;
        Ok(SeriesWriter {
            csv_path,
            h5_path: dir.join(H5_NAME),
            data: vec![Vec::new(); columns.len()],
            columns,
            csv,
            unflushed: 0,
        })
    }

    /// Creates `dir/series.csv` holding `data` (column-major, as [`SeriesWriter::data`] returns it) and
    /// continues from there: a restart rewrites the rows up to its checkpoint.
    pub fn resume(dir: &Path, columns: Vec<String>, data: Vec<Vec<f64>>) -> Result<SeriesWriter> {
        let mut w = SeriesWriter::create(dir, columns)?;
        if data.len() != w.columns.len() || data.iter().any(|c| c.len() != data[0].len()) {
            return Err(IoError::Invalid {
                path: w.csv_path.clone(),
                reason: format!(
                    "resumed series has {} columns of unequal or wrong length, expected {}",
                    data.len(),
                    w.columns.len()
                ),
            });
        }
        let rows = data.first().map_or(0, Vec::len);
        let mut row = vec![0.0; data.len()];
        for r in 0..rows {
            for (v, col) in row.iter_mut().zip(&data) {
                *v = col[r];
            }
            w.push(&row)?;
        }
        w.flush()?;
        Ok(w)
    }

    /// Everything pushed so far, column-major.
    pub fn data(&self) -> &[Vec<f64>] {
        &self.data
    }

    /// Column names, in file order.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Number of rows pushed so far.
    pub fn len(&self) -> usize {
        self.data.first().map_or(0, Vec::len)
    }

    /// True before the first row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends one row; its length must equal the number of columns.
    ///
    /// Values are written with `{}`, Rust's shortest representation that
    /// parses back to the identical f64.
    pub fn push(&mut self, row: &[f64]) -> Result<()> {
        if row.len() != self.columns.len() {
            return Err(IoError::Invalid {
                path: self.csv_path.clone(),
                reason: format!(
                    "row {} has {} values but there are {} columns",
                    self.len(),
                    row.len(),
                    self.columns.len()
                ),
            });
        }
        let mut line = String::with_capacity(row.len() * 24);
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&v.to_string());
        }
        line.push('\n');
        self.csv
            .write_all(line.as_bytes())
            .map_err(io_err(&self.csv_path))?;
        for (col, v) in self.data.iter_mut().zip(row) {
            col.push(*v);
        }
        self.unflushed += 1;
        if self.unflushed >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Pushes buffered CSV rows to the OS.
    pub fn flush(&mut self) -> Result<()> {
        self.csv.flush().map_err(io_err(&self.csv_path))?;
        self.unflushed = 0;
        Ok(())
    }

    /// Flushes the CSV and writes `series.h5` via `series.h5.tmp` + rename, with `complete = 1`.
    pub fn finish(self) -> Result<()> {
        self.finish_with_status(true, "complete")
    }

    /// Like [`SeriesWriter::finish`], for a run that stopped early as well: `complete` is the HDF5
    /// attribute (0 for a failed or interrupted run, so nothing looks whole that is not) and `status` a
    /// text attribute; an incomplete CSV gets a last `# status: ...` comment line.
    pub fn finish_with_status(mut self, complete: bool, status: &str) -> Result<()> {
        if !complete {
            let line = status.replace(['\n', '\r'], " ");
            writeln!(self.csv, "# status: {line}").map_err(io_err(&self.csv_path))?;
        }
        self.flush()?;
        self.csv
            .get_ref()
            .sync_all()
            .map_err(io_err(&self.csv_path))?;
        let tmp = tmp_path(&self.h5_path);
        if let Err(e) = self.write_h5(&tmp, complete, status) {
            // Best effort: a half-written temporary is useless; the original
            // error is what matters to the caller.
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
        std::fs::rename(&tmp, &self.h5_path).map_err(io_err(&self.h5_path))
    }

    fn write_h5(&self, tmp: &Path, complete: bool, status: &str) -> Result<()> {
        let err = h5_err(tmp);
        let file = hdf5::File::create(tmp).map_err(h5_err(tmp))?;
        let group = file.create_group(H5_GROUP).map_err(h5_err(tmp))?;
        for (name, values) in self.columns.iter().zip(&self.data) {
            group
                .new_dataset_builder()
                .with_data(values.as_slice())
                .create(name.as_str())
                .map_err(h5_err(tmp))?;
        }
        let names = self
            .columns
            .iter()
            .map(|c| c.parse::<VarLenUnicode>())
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| IoError::Invalid {
                path: tmp.to_path_buf(),
                reason: format!("column name not storable as HDF5 string: {e}"),
            })?;
        group
            .new_attr_builder()
            .with_data(names.as_slice())
            .create("columns")
            .map_err(h5_err(tmp))?;
        let status: VarLenUnicode = status.parse().map_err(|e| IoError::Invalid {
            path: tmp.to_path_buf(),
            reason: format!("status not storable as HDF5 string: {e}"),
        })?;
        group
            .new_attr::<VarLenUnicode>()
            .create("status")
            .and_then(|a| a.write_scalar(&status))
            .map_err(h5_err(tmp))?;
        // Written last: readers trust the file only when this is 1.
        group
            .new_attr::<u8>()
            .create("complete")
            .and_then(|a| a.write_scalar(&u8::from(complete)))
            .map_err(h5_err(tmp))?;
        file.close().map_err(err)
    }
}
