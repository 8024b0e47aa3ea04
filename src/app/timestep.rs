//! The time step and the rejected-step retry of the run driver.
//!
//! With `numerics.dt_policy = "fixed"` every step is `numerics.dt`. With `"cfl"` [`DtController`]
//! sets it from the last step's maxima: dt = cfl l0 / v_max, also bounded by the force, viscous and
//! roll-ODE limits and by a growth of at most 10% a step, within dt_min..dt_max (below dt_min the run
//! stops with a dt collapse that names the fastest particle). Either way the last step is cut to land
//! on the end time. Under the CFL policy a step in which a particle moved more than 0.5 l0
//! (`mps::guards::MAX_COURANT`) is taken again from the state before it with dt/2, up to
//! `numerics.max_retries` times ([`Run::step_with_retries`]); [`LastGood`] holds that state, which is
//! also what the checkpoint of a failed run keeps.

use super::sim::{Run, SimError};
use crate::base::geometry::{Pose, Vec3};
use crate::config::case::{Case, DtPolicy};
use crate::io::checkpoint::{self, RunState};
use crate::mps::fault::{self, FaultKind, Injection};
use crate::mps::step::{Fluid, StepError, StepReport};
use crate::parallel::domain::Domain;
use crate::particles::{Kind, Particles};
use crate::tank::motion::MotionSample;

/// The CFL policy: dt = min(cfl l0 / v_max, 0.25 sqrt(l0 / a_max), 0.25 l0^2 / nu, the roll-ODE bound,
/// dt_max, 1.1 x the last dt), from the last step's maxima (identical on every rank: they are reduced in the step).
#[derive(Debug, Clone, Copy, Default)]
pub struct DtController {
    pub v_max: f64,
    pub a_max: f64,
    /// The last step taken; dt grows by at most 10% a step from the case's dt, so the start and the
    /// recovery after an impact are not taken in one jump.
    pub last_dt: f64,
}

impl DtController {
    /// v_max, a_max, last_dt: the state a checkpoint keeps.
    pub fn to_array(&self) -> [f64; 3] {
        [self.v_max, self.a_max, self.last_dt]
    }

    pub fn from_array(a: [f64; 3]) -> DtController {
        DtController {
            v_max: a[0],
            a_max: a[1],
            last_dt: a[2],
        }
    }

    pub fn observe(&mut self, v_max: f64, a_max: f64) {
        self.v_max = v_max;
        self.a_max = a_max;
    }

    /// The next step, or Err(the step) when it falls below dt_min (a dt collapse; the caller names
    /// the fastest particle).
    pub fn next(&self, case: &Case, ode_bound: f64) -> Result<f64, f64> {
        let l0 = case.numerics.l0;
        let bound = |num: f64, den: f64| if den > 0.0 { num / den } else { f64::INFINITY };
        let cfl = bound(case.numerics.cfl * l0, self.v_max);
        let force = 0.25 * bound(l0, self.a_max).sqrt();
        let visc = bound(0.25 * l0 * l0, case.fluid.kinematic_viscosity);
        let grow = if self.last_dt > 0.0 {
            1.1 * self.last_dt
        } else {
            case.numerics.dt
        };
        let dt = cfl
            .min(force)
            .min(visc)
            .min(ode_bound)
            .min(case.dt_max())
            .min(grow);
        if dt.is_nan() || dt < case.numerics.dt_min {
            return Err(dt);
        }
        Ok(dt)
    }
}

/// The state before the step in progress: a failed step falls back on it for its checkpoint.
#[derive(Default)]
pub(super) struct LastGood {
    pub(super) particles: Particles,
    pub(super) state: RunState,
    pub(super) series_rows: usize,
    /// The motion before the step (what a retried step starts from).
    pub(super) sample: MotionSample,
}

impl<'a> Run<'a> {
    /// One step. With the CFL policy a step in which a particle moved more than MAX_COURANT spacings
    /// (a sudden acceleration the last step's speeds could not foresee), or with mirror walls one in
    /// which a fluid particle crossed a wall, is taken again from the state before it with half the
    /// dt, up to `numerics.max_retries` times (the last try's crossings are mirrored by the guard);
    /// each retry is counted in the series (`rejected_steps`). Any other failure, or the last retry's, stops the run. Collective.
    pub(super) fn step_with_retries(&mut self) -> Result<(f64, Pose, StepReport, f64), SimError> {
        let mut cap = f64::INFINITY;
        let mut tries = 0;
        self.retries_this_step = 0;
        loop {
            let dt = self.next_dt(cap)?;
            let retry_left = self.case.numerics.dt_policy == DtPolicy::Cfl
                && tries < self.case.numerics.max_retries;
            if let Some(f) = self.fluid.as_mut() {
                f.reject_crossings = retry_left && f.params.ds_mirror_walls;
            }
            let (pose_old, pose_new) = self.advance_pose(dt);
            match self.fluid_step(dt, &pose_old, &pose_new) {
                Ok((report, front)) => return Ok((dt, pose_new, report, front)),
                Err(SimError::Step {
                    source: StepError::TooFast { .. },
                    ..
                }) if self.case.numerics.dt_policy == DtPolicy::Cfl
                    && tries < self.case.numerics.max_retries =>
                {
                    self.restore_state_before_step();
                    cap = 0.5 * dt;
                    tries += 1;
                    self.retries_this_step = tries as u64;
                    self.rejected_steps += 1;
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Puts back what a failed step changed: the particles, the roll ODE and the motion sample.
    fn restore_state_before_step(&mut self) {
        if let Some(f) = self.fluid.as_mut() {
            f.restore_owned(&self.last_good.particles);
        }
        if let Some(s) = self.last_good.state.roll {
            checkpoint::restore_roll(&mut self.motion, s);
        }
        self.sample = self.last_good.sample;
    }

    pub(super) fn keep_state_before_step(&mut self) {
        if let Some(f) = self.fluid.as_ref() {
            f.p.copy_owned_to(&mut self.last_good.particles);
        }
        // The index of snapshots is not needed here: a failed step keeps the one already written.
        self.last_good.state = self.state(&[]);
        self.last_good.series_rows = self.series.as_ref().map_or(0, |s| s.len());
        self.last_good.sample = self.sample;
    }

    /// The time step from the policy, at most `cap` (a retried step), the same on every rank, cut to
    /// land on the end time ([`land_on_end`]).
    fn next_dt(&mut self, cap: f64) -> Result<f64, SimError> {
        let case = self.case;
        let mut dt = case.numerics.dt;
        if case.numerics.dt_policy == DtPolicy::Cfl {
            self.inject_speed();
            dt = match self.clock.dt_controller.next(case, self.motion.dt_bound()) {
                Ok(dt) if dt.min(cap) >= case.numerics.dt_min => dt.min(cap),
                Ok(dt) => return Err(self.dt_collapse(dt.min(cap))),
                Err(bad) => return Err(self.dt_collapse(bad)),
            };
            self.clock.dt_controller.last_dt = dt;
        }
        Ok(land_on_end(dt, case.numerics.end_time - self.clock.t))
    }

    /// Test-only (MPS_INJECT_FAULT=dt): one particle at 1e6 m/s on the injecting rank; every rank takes
    /// part in the reduction, so the controller stays the same everywhere.
    fn inject_speed(&mut self) {
        let step = self.clock.step;
        if let Some(i) = self
            .inject
            .filter(|i| i.kind == FaultKind::Dt && i.step == step)
        {
            let here = Injection::fires(&Some(i), FaultKind::Dt, step, self.domain.rank());
            if let (true, Some(f)) = (here, self.fluid.as_mut()) {
                if let Some(i) = (0..f.p.n_owned).find(|&i| f.p.kind[i] == Kind::Fluid) {
                    f.p.vel[i].x = 1e6;
                }
            }
            let v = self.domain.max_f64(if here { 1e6 } else { 0.0 });
            let c = &mut self.clock.dt_controller;
            c.v_max = c.v_max.max(v);
        }
    }

    /// The dt-collapse error, naming the fastest particle. Collective.
    fn dt_collapse(&self, bad: f64) -> SimError {
        let c = &self.clock.dt_controller;
        let l = fastest_particle(&self.fluid, &self.domain).unwrap_or(fault::Located {
            value: c.v_max,
            id: u64::MAX,
            pos: Vec3::zeros(),
            rank: 0,
        });
        let (step, time) = (self.clock.step, self.clock.t);
        SimError::Step {
            step,
            time,
            source: StepError::DtCollapse {
                dt: bad,
                dt_min: self.case.numerics.dt_min,
                speed: l.value,
                accel: c.a_max,
                id: l.id,
                x: l.pos.x,
                y: l.pos.y,
                z: l.pos.z,
                step,
                time,
            },
        }
    }
}

/// The fastest fluid particle over all ranks (its speed, id and position), for the CFL step and the
/// dt-collapse diagnostic. Collective.
fn fastest_particle(fluid: &Option<Fluid>, domain: &Domain) -> Option<fault::Located> {
    let local = fluid.as_ref().and_then(|f| {
        (0..f.p.n_owned)
            .filter(|&i| f.p.kind[i] == Kind::Fluid)
            .map(|i| (f.p.vel[i].norm(), f.p.id[i], f.p.pos[i]))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    });
    fault::global_argmax(domain, local)
}

/// The step `dt` cut so the run lands on the end time, `left` seconds away. A whole number of steps
/// left keeps dt. Otherwise, within the last ten steps, the rest is split into equal steps, each at
/// least 0.9 dt, rather than full steps and a short remainder: a step much shorter than the one before
/// kicks the fluid, since the density-error part of the PPE source, (n0 - n*) / (n0 dt^2), answers the
/// error the longer steps left with a pressure that grows as 1/dt^2 (docs/stability.md, "The last
/// step").
fn land_on_end(dt: f64, left: f64) -> f64 {
    let steps = left / dt;
    let whole = steps.round();
    let dt = if (steps - whole).abs() <= 1e-9 * steps.max(1.0) {
        if whole <= 1.0 {
            left
        } else {
            dt
        }
    } else if steps < 10.0 {
        left / steps.ceil()
    } else {
        dt
    };
    dt.max(1e-12)
}

#[cfg(test)]
mod tests {
    use super::land_on_end;

    #[test]
    fn the_last_steps_land_on_the_end_time_without_a_short_remainder() {
        // 9.5 steps left: ten equal steps of 0.95 dt.
        let (dt, mut t, end) = (1.0e-3, 0.0, 9.5e-3);
        let mut steps = Vec::new();
        while t < end {
            let h = land_on_end(dt, end - t);
            steps.push(h);
            t += h;
        }
        assert!((t - end).abs() < 1e-15, "lands on {t}");
        assert_eq!(steps.len(), 10);
        assert!(steps.iter().all(|&h| h >= 0.9 * dt), "{steps:?}");
        // A whole number of steps left keeps the step as it is.
        assert_eq!(land_on_end(dt, 3.0 * dt), dt);
        assert_eq!(land_on_end(dt, dt), dt);
        assert_eq!(land_on_end(dt, 12.5 * dt), dt);
    }
}
