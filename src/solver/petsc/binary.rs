//! PETSc binary files: a matrix and its vectors written for offline solver studies (`-mps_dump_ppe`),
//! and read back by `mps-petsc ppe-bench`.

use super::error::{check, PetscError, PetscResult};
use super::mat::Matrix;
use super::vector::Vector;
use super::{sys, Petsc, PetscInt};
use mpi::traits::AsRaw;
use std::marker::PhantomData;

impl<'p> Matrix<'p> {
    /// Writes the matrix, then `vectors`, in PETSc binary format (for offline preconditioner studies).
    pub fn dump_binary<C: AsRaw<Raw = sys::MPI_Comm>>(
        &self,
        comm: &C,
        path: &std::path::Path,
        vectors: &[&Vector<'p>],
    ) -> PetscResult<()> {
        let mut viewer =
            open_binary_viewer(comm.as_raw(), path, sys::PetscFileMode::FILE_MODE_WRITE)?;
        unsafe {
            // The upper-triangle form would be written as a triangle; the file holds the full matrix.
            let mut full: sys::Mat = std::ptr::null_mut();
            let mut r = if self.upper.is_some() {
                check(sys::MatConvert(
                    self.raw,
                    sys::MATAIJ.as_ptr().cast(),
                    sys::MatReuse::MAT_INITIAL_MATRIX,
                    &mut full,
                ))
                .and_then(|_| check(sys::MatView(full, viewer)))
            } else {
                check(sys::MatView(self.raw, viewer))
            };
            if !full.is_null() {
                sys::MatDestroy(&mut full);
            }
            for v in vectors {
                r = r.and_then(|_| check(sys::VecView(v.raw, viewer)));
            }
            sys::PetscViewerDestroy(&mut viewer);
            r
        }
    }
}

/// PetscViewerBinaryOpen on `path`; the caller destroys the viewer.
fn open_binary_viewer(
    comm: sys::MPI_Comm,
    path: &std::path::Path,
    mode: sys::PetscFileMode,
) -> PetscResult<sys::PetscViewer> {
    let cpath = std::ffi::CString::new(path.to_string_lossy().as_bytes()).map_err(|_| {
        PetscError::Usage {
            message: format!("path {} contains a NUL byte", path.display()),
        }
    })?;
    let mut viewer: sys::PetscViewer = std::ptr::null_mut();
    // SAFETY: cpath outlives the call; PETSc writes the new viewer handle into `viewer`.
    unsafe {
        check(sys::PetscViewerBinaryOpen(
            comm,
            cpath.as_ptr(),
            mode,
            &mut viewer,
        ))?;
    }
    Ok(viewer)
}

/// A PETSc binary file opened for reading, objects in the order they were written.
pub struct BinaryReader<'p> {
    viewer: sys::PetscViewer,
    comm: sys::MPI_Comm,
    _petsc: PhantomData<&'p Petsc<'p>>,
}

impl<'p> BinaryReader<'p> {
    pub fn open<C: AsRaw<Raw = sys::MPI_Comm>>(
        _petsc: &'p Petsc<'p>,
        comm: &C,
        path: &std::path::Path,
    ) -> PetscResult<Self> {
        let viewer = open_binary_viewer(comm.as_raw(), path, sys::PetscFileMode::FILE_MODE_READ)?;
        Ok(BinaryReader {
            viewer,
            comm: comm.as_raw(),
            _petsc: PhantomData,
        })
    }

    /// The next object as an AIJ matrix (or the type of `-mat_type`), rows split by PETSc's default
    /// layout.
    pub fn matrix(&mut self) -> PetscResult<Matrix<'p>> {
        let mut raw: sys::Mat = std::ptr::null_mut();
        let (mut m, mut n): (PetscInt, PetscInt) = (0, 0);
        unsafe {
            check(sys::MatCreate(self.comm, &mut raw))?;
            let r = check(sys::MatSetType(raw, sys::MATAIJ.as_ptr().cast()))
                .and_then(|_| check(sys::MatSetFromOptions(raw)))
                .and_then(|_| check(sys::MatLoad(raw, self.viewer)))
                .and_then(|_| check(sys::MatGetLocalSize(raw, &mut m, &mut n)));
            if let Err(e) = r {
                sys::MatDestroy(&mut raw);
                return Err(e);
            }
        }
        Ok(Matrix {
            raw,
            local_rows: m as usize,
            split: None,
            coo_len: None,
            upper: None,
            _petsc: PhantomData,
        })
    }

    /// The next object as a vector laid out like `like`'s rows.
    pub fn vector(&mut self, like: &Matrix<'p>) -> PetscResult<Vector<'p>> {
        let mut raw: sys::Vec = std::ptr::null_mut();
        unsafe {
            check(sys::MatCreateVecs(like.raw, &mut raw, std::ptr::null_mut()))?;
            if let Err(e) = check(sys::VecLoad(raw, self.viewer)) {
                sys::VecDestroy(&mut raw);
                return Err(e);
            }
        }
        Ok(Vector::from_raw(raw, like.local_rows))
    }
}

impl Drop for BinaryReader<'_> {
    fn drop(&mut self) {
        unsafe {
            sys::PetscViewerDestroy(&mut self.viewer);
        }
    }
}
