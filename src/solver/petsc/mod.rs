//! The safe PETSc layer. Every `unsafe` call into PETSc lives in this module tree; physics code sees
//! [`Petsc`], [`Matrix`], [`Vector`] and [`Ksp`] only. Objects borrow the [`Petsc`] guard, so the compiler
//! enforces the order "destroy objects, PetscFinalize, drop the rsmpi universe".

mod binary;
mod error;
mod ksp;
mod mat;
mod split_csr;
pub(crate) mod sys;
mod upper;
mod vector;

pub use binary::BinaryReader;
pub use error::{PetscError, PetscResult};
pub use ksp::{Ksp, KspSettings, SolveStats};
pub use mat::{Matrix, MatrixInfo, SplitCsr};
pub use vector::Vector;

use error::{check, check_in_drop};
use std::ffi::{CStr, CString};
use std::marker::PhantomData;

/// PETSc's integer type (32-bit in Debian's build).
pub type PetscInt = sys::PetscInt;

/// Init/finalize guard. Created after `mpi::initialize()`, dropped before the universe.
pub struct Petsc<'u> {
    _universe: PhantomData<&'u mpi::environment::Universe>,
}

impl<'u> Petsc<'u> {
    /// Initializes PETSc on top of an already initialized MPI. `petsc_args` are command-line options for
    /// PETSc (`-ksp_type cg`, `-log_view`, ...), given without the program name.
    pub fn initialize(
        _universe: &'u mpi::environment::Universe,
        petsc_args: &[String],
    ) -> PetscResult<Self> {
        // PETSc keeps pointers into argv for the life of the process (PetscGetArgs), so leak them once.
        let mut owned: Vec<CString> = vec![CString::new("mps-petsc").expect("static name")];
        for a in petsc_args {
            owned.push(CString::new(a.as_str()).map_err(|_| PetscError::Usage {
                message: format!("PETSc option {a:?} contains a NUL byte"),
            })?);
        }
        let ptrs: Vec<*mut std::os::raw::c_char> = owned
            .into_iter()
            .map(|c| c.into_raw())
            .chain(std::iter::once(std::ptr::null_mut()))
            .collect();
        let argv: &'static mut [*mut std::os::raw::c_char] = Box::leak(ptrs.into_boxed_slice());
        let argc: &'static mut std::os::raw::c_int =
            Box::leak(Box::new((argv.len() - 1) as std::os::raw::c_int));
        let argv_ptr: &'static mut *mut *mut std::os::raw::c_char =
            Box::leak(Box::new(argv.as_mut_ptr()));
        unsafe {
            check(sys::PetscInitialize(
                argc,
                argv_ptr,
                std::ptr::null(),
                std::ptr::null(),
            ))?;
            error::install_error_handler()?;
        }
        Ok(Petsc {
            _universe: PhantomData,
        })
    }

    /// Sets a PETSc option unless the user already gave it on the command line, so that code defaults
    /// never override `-pc_hypre_...` and friends.
    pub fn set_default_option(&self, name: &str, value: &str) -> PetscResult<()> {
        let cname = cstring(name)?;
        let cvalue = cstring(value)?;
        let mut set: sys::PetscBool = sys::PetscBool::PETSC_FALSE;
        unsafe {
            check(sys::PetscOptionsHasName(
                std::ptr::null_mut(),
                std::ptr::null(),
                cname.as_ptr(),
                &mut set,
            ))?;
            if set == sys::PetscBool::PETSC_FALSE {
                check(sys::PetscOptionsSetValue(
                    std::ptr::null_mut(),
                    cname.as_ptr(),
                    cvalue.as_ptr(),
                ))?;
            }
        }
        Ok(())
    }

    /// True when the option was given (on the command line or by `set_default_option`).
    pub fn has_option(&self, name: &str) -> PetscResult<bool> {
        let cname = cstring(name)?;
        let mut set: sys::PetscBool = sys::PetscBool::PETSC_FALSE;
        unsafe {
            check(sys::PetscOptionsHasName(
                std::ptr::null_mut(),
                std::ptr::null(),
                cname.as_ptr(),
                &mut set,
            ))?;
        }
        Ok(set == sys::PetscBool::PETSC_TRUE)
    }

    /// The value of a string option, None when it was not given.
    pub fn option_value(&self, name: &str) -> PetscResult<Option<String>> {
        let cname = cstring(name)?;
        let mut buf = vec![0 as std::os::raw::c_char; 4096];
        let mut set: sys::PetscBool = sys::PetscBool::PETSC_FALSE;
        unsafe {
            check(sys::PetscOptionsGetString(
                std::ptr::null_mut(),
                std::ptr::null(),
                cname.as_ptr(),
                buf.as_mut_ptr(),
                buf.len(),
                &mut set,
            ))?;
        }
        if set != sys::PetscBool::PETSC_TRUE {
            return Ok(None);
        }
        let s = unsafe { std::ffi::CStr::from_ptr(buf.as_ptr()) };
        Ok(Some(s.to_string_lossy().into_owned()))
    }

    /// Registers a log stage so `-log_view` reports the time of each solver phase.
    pub fn register_stage(&self, name: &str) -> PetscResult<LogStage> {
        let cname = cstring(name)?;
        let mut stage: sys::PetscLogStage = 0;
        unsafe { check(sys::PetscLogStageRegister(cname.as_ptr(), &mut stage))? };
        Ok(LogStage(stage))
    }

    /// PETSc's version string, for `--version` and run logs.
    pub fn version(&self) -> String {
        let mut buf = [0 as std::os::raw::c_char; 256];
        unsafe {
            if sys::PetscGetVersion(buf.as_mut_ptr(), buf.len()) != 0 {
                return "unknown".into();
            }
            CStr::from_ptr(buf.as_ptr()).to_string_lossy().into_owned()
        }
    }
}

impl Drop for Petsc<'_> {
    fn drop(&mut self) {
        check_in_drop(unsafe { sys::PetscFinalize() }, "PetscFinalize");
    }
}

/// A PETSc log stage; `push` returns a guard that pops it when dropped.
#[derive(Clone, Copy, Debug)]
pub struct LogStage(sys::PetscLogStage);

impl LogStage {
    /// Makes this the current stage until the guard drops.
    pub fn push(self) -> PetscResult<StageGuard> {
        unsafe { check(sys::PetscLogStagePush(self.0))? };
        Ok(StageGuard { _private: () })
    }
}

/// Pops the stage its `push` made current, on drop. Only a successful push makes one, so pushes and pops
/// stay paired.
pub struct StageGuard {
    _private: (),
}

impl Drop for StageGuard {
    fn drop(&mut self) {
        check_in_drop(unsafe { sys::PetscLogStagePop() }, "PetscLogStagePop");
    }
}

fn cstring(s: &str) -> PetscResult<CString> {
    CString::new(s).map_err(|_| PetscError::Usage {
        message: format!("string {s:?} contains a NUL byte"),
    })
}
