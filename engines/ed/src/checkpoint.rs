//! The engine's checkpoint: every field that decides a future event.

use crate::cells::fewest_cells_per_side;
use crate::grid::{Divisor, MAX_CELLS_PER_SIDE};
use crate::lists::SHELL_RANGE;
use crate::queue::Calendar;
use crate::state::{EdConfig, EdCounters, EdEngine, Strategy};
use crate::types::{Body, Events, List, Pending, MAX_NEIGHBOURS, NONE};
use hardsoft_core::{Checkpoint, CheckpointError, Dec, Enc, PeriodicBox, TimeHistogram};

impl<const D: usize> Checkpoint for EdEngine<D> {
    /// Every field that decides a future event as it is: the calendar, the
    /// order of the cell lists and the particle order (ties and round-off
    /// follow them), the list members; only the image shifts are derived.
    fn save(&self, e: &mut Enc) {
        e.str("ed");
        e.usize(D);
        let c = &self.config;
        for x in [self.length, self.mass, c.restitution, c.contact_time, self.sigma_ref, self.growth, self.t_ref] {
            e.f64(x);
        }
        for x in [self.sigma_max, self.shell, self.cell_width, self.time, self.virial, self.rapid_dt] {
            e.f64(x);
        }
        e.usize(self.ncell);
        e.u8(match self.strategy {
            Strategy::Cells => 0,
            Strategy::NeighbourLists => 1,
        });
        let c = self.counters;
        for x in [c.collisions, c.tc_elastic, c.crossings, c.stale, self.next_resort] {
            e.u64(x);
        }
        e.seq(&self.body, |e, b| {
            e.vector(&b.x);
            e.vector(&b.v);
            e.f64(b.t);
            e.u32(b.next);
            e.u32(b.cell);
        });
        e.u32s(&self.stamp);
        // The best events, then the runner-ups.
        for k in 0..2 {
            let events: Vec<Pending> = self.events.iter().map(|e| e.0[k]).collect();
            e.seq(&events, |e, p| {
                e.f64(p.time);
                e.u32(p.partner);
                e.u32(p.stamp);
            });
        }
        // Bit 0: the history; bit 1: the contact statistics, whose unit
        // and histogram follow the calendar (a run without writes the
        // bytes it wrote before they existed).
        e.u8(u8::from(self.history) | u8::from(self.intervals.is_some()) << 1);
        e.f64s(&self.last_collision);
        e.u32s(&self.rapid.iter().map(|&r| u32::from(r)).collect::<Vec<_>>());
        e.u32s(&self.id);
        e.vectors(&self.lists.iter().map(|l| l.centre).collect::<Vec<_>>());
        // The members only: a list's slots past its count hold its owner.
        e.seq(&self.lists, |e, l| e.u32s(&l.members[..l.len as usize]));
        e.u32s(&self.head);
        self.queue.save(e);
        if let Some(h) = &self.intervals {
            e.f64(self.config.contact_stats.expect("kept with a unit"));
            h.save(e);
        }
    }

    fn load(d: &mut Dec) -> Result<Self, CheckpointError> {
        let invalid = |what: String| CheckpointError::Invalid(format!("ED snapshot: {what}"));
        let tag = d.string()?;
        if tag != "ed" {
            return Err(CheckpointError::Invalid(format!("a snapshot of the `{tag}` engine, read as ED")));
        }
        let dim = d.usize()?;
        if dim != D {
            return Err(CheckpointError::Invalid(format!("an ED engine of dimension {dim}, read as {D}")));
        }
        let (length, mass, restitution, contact_time) = (d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let (sigma_ref, growth, t_ref) = (d.f64()?, d.f64()?, d.f64()?);
        let (sigma_max, shell) = (d.f64()?, d.f64()?);
        let (cell_width, time, virial, rapid_dt) = (d.f64()?, d.f64()?, d.f64()?, d.f64()?);
        let ncell = d.usize()?;
        let strategy = match d.u8()? {
            0 => Strategy::Cells,
            1 => Strategy::NeighbourLists,
            s => return Err(invalid(format!("partner search {s}"))),
        };
        let counters = EdCounters { collisions: d.u64()?, tc_elastic: d.u64()?, crossings: d.u64()?, stale: d.u64()? };
        let next_resort = d.u64()?;
        let body = d.seq(8 * (2 * D + 1) + 8, |d| {
            Ok(Body { x: d.vector()?, v: d.vector()?, t: d.f64()?, next: d.u32()?, cell: d.u32()? })
        })?;
        let stamp = d.u32s()?;
        let mut events = || d.seq(16, |d| Ok(Pending { time: d.f64()?, partner: d.u32()?, stamp: d.u32()? }));
        let (pending, runner_up) = (events()?, events()?);
        let flags = d.u8()?;
        if flags > 3 {
            return Err(invalid(format!("history flags {flags}")));
        }
        let (history, stats) = (flags & 1 == 1, flags & 2 == 2);
        let (last_collision, rapid, id) = (d.f64s()?, d.u32s()?, d.u32s()?);
        let centre = d.vectors()?;
        let lists = d.seq(8, |d| d.u32s())?;
        let head = d.u32s()?;

        let n = body.len();
        if n < 2 {
            return Err(invalid(format!("{n} particles")));
        }
        let lengths = [
            ("stamps", stamp.len()),
            ("pending events", pending.len()),
            ("runner-up events", runner_up.len()),
            ("ids", id.len()),
        ];
        if let Some((what, len)) = lengths.iter().find(|(_, len)| *len != n) {
            return Err(invalid(format!("{len} {what} for {n} particles")));
        }
        let history_len = if history { n } else { 0 };
        let last_len = if history || stats { n } else { 0 };
        if last_collision.len() != last_len || rapid.len() != history_len {
            return Err(invalid(format!(
                "{} last collision times and {} rapid counts for {n} particles (history {history})",
                last_collision.len(),
                rapid.len()
            )));
        }
        let Ok(rapid) = rapid.iter().map(|&r| u16::try_from(r)).collect::<Result<Vec<u16>, _>>() else {
            return Err(invalid("a rapid-collision count beyond 65535".into()));
        };
        let with_lists = strategy == Strategy::NeighbourLists;
        let list_len = if with_lists { n } else { 0 };
        if centre.len() != list_len || lists.len() != list_len {
            return Err(invalid(format!(
                "{} list centres and {} lists for {n} particles with {strategy:?}",
                centre.len(),
                lists.len()
            )));
        }
        let ncells = u32::try_from(ncell).ok().and_then(|c| c.checked_pow(D as u32)).map(|c| c as usize);
        if ncell == 0 || ncell > MAX_CELLS_PER_SIDE || ncells != Some(head.len()) {
            return Err(invalid(format!("{} cell heads for {ncell}^{D} cells", head.len())));
        }
        // `setup` lays out one cell or enough for the scans' images.
        let fewest = fewest_cells_per_side(strategy);
        if ncell != 1 && ncell < fewest {
            return Err(invalid(format!("{ncell} cells per side with {strategy:?} (1 or at least {fewest})")));
        }
        if !(SHELL_RANGE.0..=SHELL_RANGE.1).contains(&shell) {
            return Err(invalid(format!("list shell {shell} (allowed {} to {})", SHELL_RANGE.0, SHELL_RANGE.1)));
        }
        // Indices out of range would panic later; refuse them here.
        let particle = |j: u32| j == NONE || (j as usize) < n;
        let mut seen = vec![false; n];
        let ids_ok = id.iter().all(|&k| (k as usize) < n && !std::mem::replace(&mut seen[k as usize], true));
        if !(ids_ok
            && body.iter().all(|b| particle(b.next) && (b.cell as usize) < head.len())
            && head.iter().all(|&j| particle(j))
            && pending.iter().chain(&runner_up).all(|p| particle(p.partner))
            && lists.iter().all(|l| l.len() <= MAX_NEIGHBOURS && l.iter().all(|&j| (j as usize) < n)))
        {
            return Err(invalid("a particle or cell index out of range".into()));
        }
        let lists: Vec<List<D>> = centre
            .iter()
            .zip(&lists)
            .enumerate()
            .map(|(owner, (&centre, l))| {
                let mut members = [owner as u32; MAX_NEIGHBOURS];
                members[..l.len()].copy_from_slice(l);
                List { centre, len: l.len() as u32, members }
            })
            .collect();
        let queue = Calendar::load(d, n)?;
        let (contact_stats, intervals) = if stats {
            let unit = d.f64()?;
            if !(unit.is_finite() && unit > 0.0) {
                return Err(invalid(format!("contact statistics unit {unit}")));
            }
            (Some(unit), Some(Box::new(TimeHistogram::load(d)?)))
        } else {
            (None, None)
        };
        let mut e = Self {
            pbox: PeriodicBox { length },
            length,
            mass,
            config: EdConfig { restitution, contact_time, contact_stats },
            sigma_ref,
            growth,
            t_ref,
            body,
            stamp,
            events: pending.into_iter().zip(runner_up).map(|(a, b)| Events([a, b])).collect(),
            history,
            last_collision,
            rapid,
            id,
            next_resort,
            strategy,
            // Chosen anew: the resuming machine may differ (same bits).
            simd: hardsoft_core::SimdPath::chosen().map_err(|e| CheckpointError::Invalid(e.to_string()))?,
            sigma_max,
            shell,
            lists,
            ncell,
            cell_divisor: Divisor::new(ncell),
            cell_width,
            head,
            images: Vec::new(),
            queue,
            time,
            counters,
            virial,
            rapid_dt,
            intervals,
        };
        e.images = e.one_cell_images();
        Ok(e)
    }
}
