//! The integrator: one step of velocity Verlet as LAMMPS `Verlet::run`
//! orders it (see the module documentation of [`super`]), with a failed step
//! undone so that the engine keeps showing the last good one.

use super::data::MdEngine;
use super::kernels::{finite, kick, Drift, Flags};
use super::threads::drift_blocks;
use hardsoft_core::EngineError;

impl<const D: usize> MdEngine<D> {
    /// One step; on a guard's error the engine keeps the last good step and
    /// refuses further steps.
    pub fn step(&mut self) -> Result<(), EngineError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        match self.try_step() {
            Ok(()) => Ok(()),
            Err(detail) => {
                let e = EngineError::Unphysical { time: self.time_at(self.steps + 1), detail };
                self.failed = Some(e.clone());
                Err(e)
            }
        }
    }

    fn try_step(&mut self) -> Result<(), String> {
        self.undo.clear();
        let result = self.try_step_inner();
        if result.is_err() {
            // Back to the last good step: positions went to `x_next`, and
            // every velocity that changed is in the log.
            for &(p, v) in self.undo.iter().rev() {
                self.v[p as usize] = v;
            }
        }
        result
    }

    fn try_step_inner(&mut self) -> Result<(), String> {
        let n = self.x.len();
        // 1. initial_integrate: v += dtfm·f; x += dtv·v. Only particles in
        // contact at the last step feel a force; the others keep v (v +
        // dtfm·0 = v, up to the sign of a zero component).
        let dtfm = self.dtfm;
        let (simd, undo) = (self.simd, &mut self.undo);
        let bad_kick = simd.run(|| kick(&self.contacts, &mut self.touching, &mut self.v, &self.f, dtfm, undo));
        let flags = self.initial_integrate(0.25 * self.skin * self.skin);
        if flags.bad || bad_kick {
            if let Some(i) = (0..n).find(|&i| !(finite(&self.x_next[i]) && finite(&self.v[i]))) {
                return Err(self.diagnose_nonfinite(i, "position", &self.x_next[i], &self.v[i]));
            }
        }
        // 2. Rebuild when a particle may have crossed half the skin.
        if flags.far {
            self.rebuild();
        }
        // 3. Forces from x(t+h) and v(t+h/2).
        let (tally, overlap_sq) = self.evaluate_forces(true);
        self.check_forces(&tally, true)?;
        // 4. final_integrate: v += dtfm·f, again only where a force acts.
        // Forces were checked finite, so only an overflow can make a
        // velocity non-finite.
        if simd.run(|| kick(&self.contacts_next, &mut self.touching, &mut self.v, &self.f_next, dtfm, &mut self.undo)) {
            if let Some(i) = (0..n).find(|&i| !finite(&self.v[i])) {
                return Err(self.diagnose_nonfinite(i, "velocity", &self.x_next[i], &self.v[i]));
            }
        }
        std::mem::swap(&mut self.x, &mut self.x_next);
        self.steps += 1;
        self.commit(&tally, overlap_sq);
        Ok(())
    }

    /// Step 1's drift into `x_next`, in blocks of particles (on the
    /// current rayon pool when there are several).
    fn initial_integrate(&mut self, far_sq: f64) -> Flags {
        let n = self.x.len();
        let drift =
            Drift { simd: self.simd, x: &self.x[..n], v: &self.v[..n], xb: &self.x_build[..n], dt: self.dt, far_sq };
        drift_blocks(&drift, &mut self.x_next[..n])
    }
}
