//! Checkpoints: the engine between two steps, saved and loaded bit for bit
//! (`tests/checkpoint.rs`: a resumed run continues as the uninterrupted
//! one does).

use super::config::MdConfig;
use super::contact_log::ContactLog;
use super::data::MdEngine;
use super::kernels::{Contact, PairForce};
use crate::law::ContactLaw;
use crate::neighbour::{Builder, Pair};
use hardsoft_core::{Checkpoint, CheckpointError, Dec, Enc, PeriodicBox, Vector};

fn save_contact<const D: usize>(e: &mut Enc, c: &Contact<D>) {
    e.u32(c.pair);
    e.u32(c.i);
    e.u32(c.j);
    e.vector(&c.force);
    e.f64(c.overlap);
    e.bool(c.opened);
}

fn load_contact<const D: usize>(d: &mut Dec) -> Result<Contact<D>, CheckpointError> {
    Ok(Contact { pair: d.u32()?, i: d.u32()?, j: d.u32()?, force: d.vector()?, overlap: d.f64()?, opened: d.bool()? })
}

impl<const D: usize> Checkpoint for MdEngine<D> {
    /// The state between two steps: positions, velocities, forces, the list
    /// with its build positions and rows, the open contacts, the counters.
    /// The rest (the step in progress, the per-block buffers) is scratch
    /// that every step fills before reading it.
    fn save(&self, e: &mut Enc) {
        let c = &self.config;
        e.str("md");
        e.usize(D);
        for x in [c.contact_time, c.restitution, c.dt, c.max_overlap] {
            e.f64(x);
        }
        // Bit 0: the clamp; bit 1: contact statistics, saved at the end
        // (a run without writes the bytes it wrote before they existed).
        e.u8(u8::from(c.clamp) | u8::from(c.contact_stats) << 1);
        for x in [self.pbox.length, self.diameter, self.mass, self.time0, self.skin, self.density] {
            e.f64(x);
        }
        e.bool(self.adaptive_skin);
        e.strings(&self.meta);
        e.vectors(&self.x);
        e.vectors(&self.v);
        e.vectors(&self.f);
        e.vectors(&self.x_build);
        self.builder.save(e, self.x.len());
        e.seq(&self.pairs, |e, p| p.save(e));
        e.seq(&self.contacts, save_contact);
        e.u64s(&self.particle_collisions);
        for x in [self.collisions, self.steps, self.rebuilds, self.multi] {
            e.u64(x);
        }
        for x in [self.overlap_sq, self.window_overlap, self.run_overlap] {
            e.f64(x);
        }
        if let Some(log) = &self.contact_log {
            log.save(e);
        }
    }

    fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let tag = d.string()?;
        if tag != "md" {
            return Err(CheckpointError::Invalid(format!("a snapshot of the `{tag}` engine, read as MD")));
        }
        let dim = d.usize()?;
        if dim != D {
            return Err(CheckpointError::Invalid(format!("an MD engine of dimension {dim}, read as {D}")));
        }
        let (contact_time, restitution, dt, max_overlap) = (d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let flags = d.u8()?;
        if flags > 3 {
            return Err(CheckpointError::Invalid(format!("MD flags {flags}")));
        }
        let (clamp, contact_stats) = (flags & 1 == 1, flags & 2 == 2);
        let config = MdConfig { contact_time, restitution, dt, max_overlap, clamp, contact_stats };
        let (length, diameter, mass, time0, skin, density) =
            (d.f64()?, d.f64()?, d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let adaptive_skin = d.bool()?;
        let bad = |what: String| CheckpointError::Invalid(what);
        let law = ContactLaw::new(config.contact_time, config.restitution, mass, config.clamp)
            .map_err(|e| bad(format!("contact law: {e}")))?;
        let pair = PairForce::new(&law, diameter);
        let meta = d.strings()?;
        let (x, v, f, x_build) = (d.vectors()?, d.vectors()?, d.vectors()?, d.vectors()?);
        let builder = Builder::load(d)?;
        let pairs = d.seq(8, Pair::load)?;
        let contacts = d.seq(12 + 8 * D + 9, load_contact)?;
        let particle_collisions = d.u64s()?;
        let (collisions, steps, rebuilds, multi) = (d.u64()?, d.u64()?, d.u64()?, d.u64()?);
        let (overlap_sq, window_overlap, run_overlap) = (d.f64()?, d.f64()?, d.f64()?);
        let n = x.len();
        let contact_log = if contact_stats { Some(Box::new(ContactLog::load(d, n)?)) } else { None };
        if n < 2 || [v.len(), f.len(), x_build.len(), particle_collisions.len()].iter().any(|&l| l != n) {
            return Err(bad(format!("MD arrays do not fit {n} particles")));
        }
        if builder.row_start.len() != n + 1
            || pairs.iter().any(|p| p.i as usize >= n || p.j() as usize >= n || p.shift() >= builder.shifts.len())
            || contacts.iter().any(|c| c.pair as usize >= pairs.len())
        {
            return Err(bad("MD neighbour list or contacts index beyond the particles".into()));
        }
        let zeros = vec![Vector::<D>::zeros(); n];
        Ok(Self {
            config,
            law,
            pbox: PeriodicBox { length },
            diameter,
            mass,
            time0,
            dt: config.dt,
            dtfm: 0.5 * config.dt / mass,
            pair,
            skin,
            adaptive_skin,
            density,
            meta,
            // Chosen anew: the resuming machine may differ (same bits).
            simd: hardsoft_core::SimdPath::chosen().map_err(|e| bad(e.to_string()))?,
            x_next: x.clone(),
            x,
            v,
            f,
            f_next: zeros,
            undo: Vec::new(),
            x_build,
            builder,
            pairs,
            contacts_next: Vec::with_capacity(contacts.capacity()),
            contacts,
            block_contacts: Vec::new(),
            touching: vec![0; n],
            particle_collisions,
            collisions,
            steps,
            rebuilds,
            overlap_sq,
            multi,
            window_overlap,
            run_overlap,
            contact_log,
            failed: None,
        })
    }
}
