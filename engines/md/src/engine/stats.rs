//! Contact statistics: what a committed step records (forces and contacts
//! made current, contacts begun, particles in several contacts, overlaps),
//! and the accessors that report it.

use super::data::MdEngine;
use super::kernels::Tally;
use hardsoft_core::Vector;

impl<const D: usize> MdEngine<D> {
    /// Makes the step in progress the current one: forces, contacts,
    /// collision counts, statistics.
    pub(super) fn commit(&mut self, t: &Tally, overlap_sq: f64) {
        std::mem::swap(&mut self.f, &mut self.f_next);
        std::mem::swap(&mut self.contacts, &mut self.contacts_next);
        // The spare force buffer is zero except where the previous step's
        // contacts acted: clear just those.
        for c in &self.contacts_next {
            self.f_next[c.i as usize] = Vector::<D>::zeros();
            self.f_next[c.j as usize] = Vector::<D>::zeros();
        }
        let mut multi = 0;
        for c in &self.contacts {
            for p in [c.i as usize, c.j as usize] {
                self.touching[p] += 1;
                multi += u64::from(self.touching[p] == 2);
                self.particle_collisions[p] += u64::from(c.opened);
            }
        }
        for c in &self.contacts {
            self.touching[c.i as usize] = 0;
            self.touching[c.j as usize] = 0;
        }
        if let Some(log) = &mut self.contact_log {
            // After the swap: the step's contacts, and the last step's.
            log.record(&self.contacts_next, &self.contacts, self.steps);
        }
        self.collisions += t.opened;
        self.multi = multi;
        self.overlap_sq = overlap_sq;
        let worst = (t.worst / self.diameter).max(0.0);
        self.window_overlap = self.window_overlap.max(worst);
        self.run_overlap = self.run_overlap.max(worst);
    }

    /// Elastic energy `Σ k δ²/2` over the open contacts.
    pub fn elastic_energy(&self) -> f64 {
        0.5 * self.law.stiffness() * self.overlap_sq
    }
    /// Kinetic plus elastic energy.
    pub fn total_energy(&self) -> f64 {
        self.kinetic() + self.elastic_energy()
    }
    /// Open contacts (pairs) now.
    pub fn open_contacts(&self) -> usize {
        self.contacts.len()
    }
    /// Mean number of open contacts per particle now (`2 · pairs / N`).
    pub fn contacts_per_particle(&self) -> f64 {
        2.0 * self.contacts.len() as f64 / self.x.len() as f64
    }
    /// Fraction of particles in two or more contacts now.
    pub fn multi_contact_fraction(&self) -> f64 {
        self.multi as f64 / self.x.len() as f64
    }
    /// Particles in 0, 1, 2 and 3 or more open contacts now (the last two
    /// together are what [`Self::multi_contact_fraction`] counts).
    pub fn contact_numbers(&self) -> [u64; 4] {
        let mut ends: Vec<u32> = self.contacts.iter().flat_map(|c| [c.i, c.j]).collect();
        ends.sort_unstable();
        let mut counts = [0u64; 4];
        for run in ends.chunk_by(|a, b| a == b) {
            counts[run.len().min(3)] += 1;
        }
        counts[0] = self.x.len() as u64 - counts[1..].iter().sum::<u64>();
        counts
    }
    /// Contact durations over `t_c`, from the step a contact opens to the
    /// step it closes (those open at the start left out), and the times
    /// between a particle's successive contact openings over `t_c`; `None`
    /// unless `MdConfig::contact_stats`.
    pub fn contact_times(&self) -> Option<(&hardsoft_core::TimeHistogram, &hardsoft_core::TimeHistogram)> {
        self.contact_log.as_deref().map(|l| (&l.durations, &l.between_openings))
    }
    /// Largest overlap / σ since the last call (0 if nothing touched); resets.
    pub fn take_max_overlap(&mut self) -> f64 {
        std::mem::take(&mut self.window_overlap)
    }
    /// Largest overlap / σ over the whole run.
    pub fn max_overlap_run(&self) -> f64 {
        self.run_overlap
    }
}
