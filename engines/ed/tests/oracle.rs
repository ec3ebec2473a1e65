//! The oracle: at every collision the engine takes, a brute-force search
//! over pairs, independent of the engine's cells, lists and calendar,
//! checks that it is the earliest contact that exists and that no pair
//! overlaps beyond round-off.
//!
//! From the state at the previous collision (time `t_k`, read through the
//! public API) every pair's next contact is the smaller root of
//! `|r + v t| = σ` (`t = c / (√Δ − b)`, `b = r·v`, `c = r² − σ²`,
//! `Δ = b² − v² c`), through the minimum image, and through every image
//! that could come within σ by the engine's next collision when the box is
//! that small. The engine then takes one collision (`Target::Collisions`),
//! at `t_e`; the pair that collided is the pair whose collision counts
//! rose. Checked:
//!
//! - no pair has a contact before `t_e` (the earliest contact the oracle
//!   finds, `t_min`, is not earlier than `t_e` beyond the tolerance);
//! - the pair that collided is at contact at `t_e` (its distance is σ to
//!   the positional round-off) and its own predicted time is `t_e` to the
//!   tolerance, so that `t_min = t_e` to it;
//! - at `t_k` no pair overlaps by more than the positional round-off.
//!
//! Tolerances, from round-off alone. A position carries the rounding of a
//! few operations on numbers of size `L` (the box) and `|v| t` (the clock
//! times the speed); engine and oracle reach a pair's separation by
//! different operations (particle clocks and image shifts against wrapped
//! positions and the minimum image), so they may differ by some tens of
//! roundings: `δx = 64 ε (L + σ + v_max t)`, ε the machine epsilon, a few
//! 1e-12 σ here. A pair's contact time follows from
//! its separation with the approach speed at contact, `v_n = √Δ / σ`, so
//! its time tolerance is `δx / v_n` plus the rounding of the clock itself
//! (`8 ε t`): a grazing pair's time is ill-conditioned, and a pair that
//! touches "earlier" by that much has overlapped by no more than `δx` at
//! `t_e`. A missed collision leaves an overlap of `v_n (t_e − t_contact)`,
//! which grows with every later event (the misses found were 3e-4 to
//! 2e-3 in time or 1e-2 to 4e-2 σ in overlap: 10^7 to 10^9 tolerances). The largest
//! normalised discrepancy (discrepancy over tolerance) of each run is
//! printed: a few 1e-2 in all runs so far.
//!
//! Coverage: every pair at every collision for N ≤ 128; for N = 500 and
//! 2000 the two particles that collided against all others at every
//! collision, and every pair every 100 collisions. Cases: cells and
//! neighbour lists, 2D and 3D, elastic and inelastic (r = 0.9) with the
//! TC rule, ν = 0.05–0.5 (and boxes of one cell, whose pairs may meet
//! through several images), 10^6 collisions per case (in release about
//! 20 s per 3D case and 12 s per 2D one, 70 s in all on two cores);
//! `HARDSOFT_ORACLE_EVENTS=10000000` checks 10^7 per case (25 min on two
//! cores shared with another build: no miss, the largest discrepancy
//! 0.05 of its tolerance).

mod common;
use hardsoft_core::lattice::maxwellian_velocities;
use hardsoft_core::{theory, Engine, State, Target};
use hardsoft_ed::{EdConfig, EdEngine, Strategy};
use std::fmt::Write as _;

const EPS: f64 = f64::EPSILON;
/// Collisions between two full scans of every pair for N > `ALL_PAIRS_UP_TO`.
const FULL_SCAN_EVERY: u64 = 100;
/// Up to this N every pair is checked at every collision.
const ALL_PAIRS_UP_TO: usize = 128;
/// The TC case: restitution, and the contact time as a fraction of the
/// Enskog time at the start.
const TC_FRACTION: f64 = 0.1;
const RESTITUTION_TC: f64 = 0.9;

/// Collisions checked per case (`HARDSOFT_ORACLE_EVENTS` to change it).
fn events_per_case() -> u64 {
    std::env::var("HARDSOFT_ORACLE_EVENTS").ok().and_then(|s| s.parse().ok()).unwrap_or(1_000_000)
}

/// One instant of the gas, from the public API, in the caller's order;
/// coordinate `k` of particle `i` in `x[k][i]` (for the vectorised pass).
struct Snap<const D: usize> {
    t: f64,
    x: [Vec<f64>; D],
    v: [Vec<f64>; D],
    counts: Vec<u64>,
    /// The largest speed.
    vmax: f64,
}

impl<const D: usize> Snap<D> {
    fn of(ed: &EdEngine<D>) -> Self {
        let s = ed.state();
        let n = s.len();
        let (mut x, mut v) = (std::array::from_fn(|_| vec![0.0; n]), std::array::from_fn(|_| vec![0.0; n]));
        let mut v2max: f64 = 0.0;
        for (i, (p, w)) in s.positions.iter().zip(&s.velocities).enumerate() {
            for k in 0..D {
                (x[k][i], v[k][i]) = (p[k], w[k]);
            }
            v2max = v2max.max(w.norm_squared());
        }
        Snap { t: ed.time(), x, v, counts: ed.particle_collisions(), vmax: v2max.sqrt() }
    }
    fn len(&self) -> usize {
        self.counts.len()
    }
    fn x(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|k| self.x[k][i])
    }
    fn v(&self, i: usize) -> [f64; D] {
        std::array::from_fn(|k| self.v[k][i])
    }
}

#[inline(always)]
fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

/// Minimum image of a coordinate difference of two wrapped positions
/// (`|d| < L`).
#[inline(always)]
fn min_image(d: f64, l: f64) -> f64 {
    if d > 0.5 * l {
        d - l
    } else if d < -0.5 * l {
        d + l
    } else {
        d
    }
}

/// A predicted contact: time from the snapshot and `√Δ` (σ times the
/// approach speed at contact).
#[derive(Clone, Copy, Debug)]
struct Contact {
    dt: f64,
    root: f64,
}

/// The earlier root of `|r + v t| = σ` for `t ≥ 0`, if the pair meets; an
/// overlapping pair that approaches meets now.
#[inline(always)]
fn contact<const D: usize>(r: &[f64; D], v: &[f64; D], sigma: f64) -> Option<Contact> {
    let b = dot(r, v);
    if b >= 0.0 {
        return None;
    }
    let c = dot(r, r) - sigma * sigma;
    let disc = b * b - dot(v, v) * c;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    let dt = if c <= 0.0 { 0.0 } else { c / (root - b) };
    Some(Contact { dt, root })
}

/// The geometry of one run: box, diameter and the pairs' common numbers.
#[derive(Clone, Copy)]
struct Geometry {
    l: f64,
    sigma: f64,
}

impl Geometry {
    /// Minimum-image separation and relative velocity of `i` to `j`.
    #[inline(always)]
    fn pair<const D: usize>(&self, s: &Snap<D>, i: usize, j: usize) -> ([f64; D], [f64; D]) {
        let (xi, xj, vi, vj) = (s.x(i), s.x(j), s.v(i), s.v(j));
        (std::array::from_fn(|k| min_image(xj[k] - xi[k], self.l)), std::array::from_fn(|k| vj[k] - vi[k]))
    }

    /// The pair's earliest contact within `horizon` of the snapshot, over
    /// every image that could come within σ by then (only the minimum
    /// image unless `L/2 − σ` is within reach). `quick` rejects, before
    /// the square root, a minimum image that cannot meet by the horizon.
    #[inline(always)]
    fn earliest<const D: usize>(&self, r: &[f64; D], v: &[f64; D], horizon: f64, quick: bool) -> Option<Contact> {
        let speed = dot(v, v).sqrt();
        let reach = speed * horizon;
        if 0.5 * self.l - self.sigma > reach {
            if quick {
                // t ≥ c / (−2b) since √Δ ≤ −b: with a margin far above its
                // round-off, so no pair is rejected that could meet.
                let b = dot(r, v);
                if b >= 0.0 || dot(r, r) - self.sigma * self.sigma > -2.0 * b * horizon * (1.0 + 1e-6) {
                    return None;
                }
            }
            return contact(r, v, self.sigma);
        }
        // Small box: each axis's shifts that can bring the pair within σ.
        let m = ((reach + self.sigma) / self.l + 0.5).ceil() as i64;
        let side = (2 * m + 1) as usize;
        let mut best: Option<Contact> = None;
        for code in 0..side.pow(D as u32) {
            let mut c = code;
            let mut rs = *r;
            for rk in rs.iter_mut() {
                *rk += ((c % side) as i64 - m) as f64 * self.l;
                c /= side;
            }
            if let Some(ct) = contact(&rs, v, self.sigma) {
                if best.is_none_or(|b| ct.dt < b.dt) {
                    best = Some(ct);
                }
            }
        }
        best
    }
}

/// What one run found.
#[derive(Default)]
struct Tally {
    collisions: u64,
    events: u64,
    full_scans: u64,
    pairs: u64,
    /// Largest |t_ab − t_e| over its tolerance (the pair taken).
    worst_taken: f64,
    /// Largest (t_e − t_min) over its tolerance (an earlier contact).
    worst_early: f64,
    /// Largest overlap over δx.
    worst_overlap: f64,
    /// Collisions the oracle saw as a contact only through the distance
    /// (a grazing pair whose predicted root round-off removed).
    grazing: u64,
    violation: Option<String>,
    /// The first pass's verdicts (a buffer kept between collisions).
    keep: Vec<u8>,
}

/// The tolerances at `t_e` (see the module's comment).
struct Tol {
    dx: f64,
    dt_clock: f64,
    sigma: f64,
}

impl Tol {
    fn new<const D: usize>(s: &Snap<D>, g: Geometry, t_e: f64) -> Self {
        let dx = 64.0 * EPS * (g.l + g.sigma + s.vmax * t_e.abs());
        Tol { dx, dt_clock: 8.0 * EPS * t_e.abs(), sigma: g.sigma }
    }
    fn time(&self, c: &Contact) -> f64 {
        self.dx * self.sigma / c.root + self.dt_clock
    }
}

/// Checks the pairs `(i, j)` for `i` in `rows` (all `j > i` when `all`,
/// else every `j ≠ i`) in snapshot `s` against the engine's next collision
/// at `t_e`: no overlap now, no contact before `t_e`. Returns the earliest
/// contact found (absolute time, its tolerance, the pair).
///
/// A first pass over all `j`, without branches (vectorised), keeps the
/// pairs that overlap, may meet within the horizon by the bound
/// `t ≥ c / (−2b)` (as `√Δ ≤ −b`, taken with a margin far above its
/// round-off), or may meet through another image; the second times those.
fn scan_pairs<const D: usize>(
    s: &Snap<D>,
    g: Geometry,
    tol: &Tol,
    t_e: f64,
    rows: &[usize],
    all: bool,
    tally: &mut Tally,
) -> Result<Option<(f64, f64, usize, usize)>, String> {
    let n = s.len();
    let horizon = (t_e - s.t).max(0.0);
    let mut min: Option<(f64, f64, usize, usize)> = None;
    let overlap_limit = -2.0 * g.sigma * tol.dx;
    let (l, half, sigma2) = (g.l, 0.5 * g.l, g.sigma * g.sigma);
    // Another image is within reach when (L/2 − σ)² ≤ v² H².
    let far = (half - g.sigma).max(0.0).powi(2);
    let (h2, bound) = (horizon * horizon, -2.0 * horizon * (1.0 + 1e-6));
    let (xs, vs) = (&s.x, &s.v);
    let mut keep = std::mem::take(&mut tally.keep);
    keep.resize(n, 0);
    for &i in rows {
        let lo = if all { i + 1 } else { 0 };
        let (xi, vi) = (s.x(i), s.v(i));
        let flags = &mut keep[lo..n];
        for (m, f) in flags.iter_mut().enumerate() {
            let j = lo + m;
            let (mut b, mut r2, mut v2) = (0.0, 0.0, 0.0);
            for k in 0..D {
                let d = xs[k][j] - xi[k];
                let d = if d > half {
                    d - l
                } else if d < -half {
                    d + l
                } else {
                    d
                };
                let w = vs[k][j] - vi[k];
                b += d * w;
                r2 += d * d;
                v2 += w * w;
            }
            let c = r2 - sigma2;
            *f = u8::from(c < 0.0 || (b < 0.0 && c <= bound * b) || far <= v2 * h2);
        }
        let mut m = 0;
        while m < flags.len() {
            // Eight verdicts at a time: most are no.
            if let Some(eight) = flags.get(m..m + 8) {
                if u64::from_ne_bytes(eight.try_into().unwrap()) == 0 {
                    m += 8;
                    continue;
                }
            }
            let j = lo + m;
            m += 1;
            if flags[m - 1] == 0 || j == i {
                continue;
            }
            let (r, v) = g.pair(s, i, j);
            let c = dot(&r, &r) - sigma2;
            if c < overlap_limit {
                let depth = g.sigma - dot(&r, &r).sqrt();
                return Err(format!("pair ({i}, {j}) overlaps by {depth:.3e} σ at t = {} (δx = {:.1e})", s.t, tol.dx));
            }
            if c < 0.0 {
                tally.worst_overlap = tally.worst_overlap.max(-c / (2.0 * g.sigma * tol.dx));
            }
            if let Some(ct) = g.earliest(&r, &v, horizon, true) {
                let t = s.t + ct.dt;
                let tt = tol.time(&ct);
                if t < t_e - tt {
                    return Err(format!(
                        "pair ({i}, {j}) meets at {t} (√Δ = {:.3e}), before the engine's collision at {t_e} by {:.3e} \
                         (tolerance {tt:.3e})",
                        ct.root,
                        t_e - t
                    ));
                }
                if t < t_e {
                    tally.worst_early = tally.worst_early.max((t_e - t) / tt);
                }
                if min.is_none_or(|m| t < m.0) {
                    min = Some((t, tt, i, j));
                }
            }
        }
        tally.pairs += (n - lo - usize::from(!all)) as u64;
    }
    tally.keep = keep;
    Ok(min)
}

/// The oracle's check of one collision: `prev` before, `next` after.
fn check_collision<const D: usize>(
    prev: &Snap<D>,
    next: &Snap<D>,
    g: Geometry,
    full: bool,
    tally: &mut Tally,
) -> Result<(), String> {
    let t_e = next.t;
    let risen: Vec<usize> = (0..prev.counts.len()).filter(|&p| next.counts[p] != prev.counts[p]).collect();
    let &[a, b] = risen.as_slice() else {
        return Err(format!("collision counts rose for {risen:?}, not for one pair"));
    };
    if next.counts[a] != prev.counts[a] + 1 || next.counts[b] != prev.counts[b] + 1 {
        return Err(format!("counts of ({a}, {b}) rose by more than one"));
    }
    let tol = Tol::new(prev, g, t_e);
    let min = if full {
        tally.full_scans += 1;
        let rows: Vec<usize> = (0..prev.len()).collect();
        scan_pairs(prev, g, &tol, t_e, &rows, true, tally)?
    } else {
        scan_pairs(prev, g, &tol, t_e, &[a, b], false, tally)?
    };
    // The pair taken: at contact at t_e (positions at t_e are those after
    // the collision), approaching before it, and predicted at t_e.
    let (r_e, _) = g.pair(next, a, b);
    let d_e = dot(&r_e, &r_e).sqrt();
    if (d_e - g.sigma).abs() > tol.dx {
        return Err(format!("the pair taken ({a}, {b}) is {:.3e} σ from contact at t = {t_e}", d_e - g.sigma));
    }
    let (r, v) = g.pair(prev, a, b);
    let v_rel = dot(&v, &v).sqrt();
    if dot(&r_e, &v) > tol.dx * v_rel {
        return Err(format!("the pair taken ({a}, {b}) was receding at t = {t_e}"));
    }
    // Through the image it touches at (horizon: twice the interval).
    match g.earliest(&r, &v, 2.0 * (t_e - prev.t) + tol.dx / v_rel.max(f64::MIN_POSITIVE), false) {
        Some(ct) => {
            let t_ab = prev.t + ct.dt;
            let tt = tol.time(&ct);
            let off = (t_ab - t_e).abs();
            if off > tt {
                return Err(format!(
                    "the pair taken ({a}, {b}) is predicted at {t_ab}, {off:.3e} from the engine's {t_e} (tolerance \
                     {tt:.3e}, √Δ = {:.3e})",
                    ct.root
                ));
            }
            tally.worst_taken = tally.worst_taken.max(off / tt);
            if let Some((t_min, tt_min, i, j)) = min {
                // Implied by the checks above; stated as the oracle's claim.
                if t_ab - t_min > tt + tt_min {
                    return Err(format!(
                        "the earliest contact is ({i}, {j}) at {t_min}, the engine took ({a}, {b}) at {t_e}"
                    ));
                }
            }
        }
        // A grazing pair: at contact by its distance, its root lost to
        // round-off (√Δ at round-off level).
        None => tally.grazing += 1,
    }
    Ok(())
}

/// An inelastic run starts afresh after this many collisions per particle,
/// from its positions with new Maxwellian velocities at the initial
/// temperature: else a long run cools without end, and a small box drifts
/// into lanes that rarely meet (a rescaling keeps those: at N = 4 the time
/// per collision grew tenfold every 100 collisions).
const RESTART_PER_PARTICLE: u64 = 20;

/// The engine for `state`, with `strategy` where the box allows it.
fn engine<const D: usize>(state: &State<D>, config: EdConfig, strategy: Strategy) -> EdEngine<D> {
    let mut ed = EdEngine::<D>::new(state, config).unwrap();
    ed.set_strategy(strategy);
    ed
}

/// One run: `collisions` checked collisions of `n` particles at `nu`.
fn run<const D: usize>(strategy: Strategy, n: usize, nu: f64, tc: bool, collisions: u64, seed: u64) -> (Tally, String) {
    let r = if tc { RESTITUTION_TC } else { 1.0 };
    let scene = common::scene(D, n, nu, r, seed, 5.0);
    let s0 = common::start::<D>(&scene);
    let contact_time = if tc { TC_FRACTION * theory::enskog_time(D, nu, s0.diameter, 1.0, s0.mass) } else { 0.0 };
    let config = EdConfig { restitution: r, contact_time, contact_stats: None };
    let t0 = s0.temperature();
    let mut ed = engine(&s0, config, strategy);
    let one_cell = ed.strategy() != strategy;
    let g = Geometry { l: s0.pbox.length, sigma: ed.diameter() };
    assert!(g.l > 2.0 * g.sigma, "a box of at least 2σ: one image at contact");
    let mut tally = Tally::default();
    let mut prev = Snap::of(&ed);
    let all = n <= ALL_PAIRS_UP_TO;
    let (mut lists_left, mut tc_elastic, mut events) = (None, 0, 0);
    let restart = if r < 1.0 { RESTART_PER_PARTICLE * n as u64 / 2 } else { u64::MAX };
    for k in 0..collisions {
        if k > 0 && k % restart == 0 {
            let c = ed.counters();
            (tc_elastic, events) = (tc_elastic + c.tc_elastic, events + c.collisions + c.crossings + c.stale);
            let mut s = ed.state();
            s.velocities = maxwellian_velocities::<D>(n, t0, s.mass, seed * 1000 + k / restart);
            ed = engine(&s, config, strategy);
            prev = Snap::of(&ed);
        }
        let target = ed.collisions() + 1;
        if let Err(e) = ed.advance(Target::Collisions(target)) {
            tally.violation = Some(format!("after {k} collisions the engine stopped: {e}"));
            break;
        }
        let next = Snap::of(&ed);
        let full = all || k % FULL_SCAN_EVERY == 0;
        if let Err(e) = check_collision(&prev, &next, g, full, &mut tally) {
            tally.violation = Some(format!("collision {k} (t = {}): {e}", next.t));
            break;
        }
        tally.collisions += 1;
        if ed.strategy() != strategy && !one_cell && lists_left.is_none() {
            lists_left = Some(k + 1);
        }
        prev = next;
    }
    let c = ed.counters();
    tally.events = events + c.collisions + c.crossings + c.stale;
    let mut what = format!("{D}D {strategy:?} N={n} nu={nu} seed={seed} {}", if tc { "TC" } else { "elastic" });
    if tc {
        let _ = write!(what, " ({} TC-elastic)", tc_elastic + c.tc_elastic);
    }
    if one_cell {
        what += " (one cell: Cells)";
    }
    if let Some(k) = lists_left {
        let _ = write!(what, " (a list full after {k}: Cells)");
    }
    (tally, what)
}

/// The runs of one case, as (N, ν, share of the case's collisions).
fn plan<const D: usize>(strategy: Strategy) -> Vec<(usize, f64, f64)> {
    let small = if D == 3 { 128 } else { 64 };
    let mut p = Vec::new();
    if strategy == Strategy::Cells {
        // Boxes of one cell, pairs meeting through several images.
        let tiny = if D == 3 { [(8, 0.25), (4, 0.05)] } else { [(4, 0.4), (3, 0.2)] };
        p.extend(tiny.map(|(n, nu)| (n, nu, 0.03)));
    }
    for nu in [0.05, 0.2, 0.35, 0.5] {
        p.push((small, nu, 0.05));
        p.push((500, nu, 0.16));
    }
    p.push((2000, 0.2, 0.005));
    p
}

/// Checks `runs` as (N, ν, collisions, seed); returns the collisions
/// checked, after printing what each run found. Panics on a miss.
fn check_runs<const D: usize>(strategy: Strategy, tc: bool, runs: &[(usize, f64, u64, u64)]) -> u64 {
    let mut report = String::new();
    let mut failures = Vec::new();
    let (mut collisions, mut events) = (0, 0);
    for &(n, nu, c, seed) in runs {
        let t0 = std::time::Instant::now();
        let (tally, what) = run::<D>(strategy, n, nu, tc, c, seed);
        collisions += tally.collisions;
        events += tally.events;
        let _ = writeln!(
            report,
            "{what}: {} collisions ({} events, {} full scans, {:.2e} pairs) in {:.1} s; worst/tolerance: taken \
             {:.2e}, earlier {:.2e}, overlap {:.2e}; grazing {}",
            tally.collisions,
            tally.events,
            tally.full_scans,
            tally.pairs as f64,
            t0.elapsed().as_secs_f64(),
            tally.worst_taken,
            tally.worst_early,
            tally.worst_overlap,
            tally.grazing
        );
        if let Some(v) = tally.violation {
            let _ = writeln!(report, "  MISS: {v}");
            failures.push(format!("{what}: {v}"));
        }
    }
    println!("{report}{D}D {strategy:?} tc={tc}: {collisions} collisions, {events} events checked");
    assert!(failures.is_empty(), "the oracle found {} misses:\n{}", failures.len(), failures.join("\n"));
    collisions
}

fn case<const D: usize>(strategy: Strategy, tc: bool) {
    let total = events_per_case();
    let plan = plan::<D>(strategy);
    let share: f64 = plan.iter().map(|r| r.2).sum();
    let runs: Vec<_> = plan
        .iter()
        .enumerate()
        .map(|(k, &(n, nu, part))| (n, nu, (total as f64 * part / share).ceil() as u64, 100 + k as u64))
        .collect();
    let collisions = check_runs::<D>(strategy, tc, &runs);
    assert!(collisions >= total, "{collisions} collisions checked, fewer than {total}");
}

/// Runs of `case` (the same seeds) in which the oracle found the engine
/// miss a collision, before the runner-up's time was kept as the bound for
/// what a crossing adds after a hand-over: at the collision counts given
/// (+1000). The 2D one (53 133) always; the 3D ones (116 198 to 339 009)
/// with the long form.
#[test]
fn oracle_runs_that_found_missed_collisions() {
    check_runs::<2>(Strategy::Cells, false, &[(500, 0.35, 54_133, 107)]);
    if events_per_case() >= 10_000_000 {
        let runs = [
            (128, 0.2, 117_198, 104),
            (500, 0.2, 207_300, 105),
            (128, 0.35, 340_009, 106),
            (500, 0.35, 242_600, 107),
            (128, 0.5, 140_832, 108),
        ];
        check_runs::<3>(Strategy::Cells, false, &runs);
    }
}

#[test]
fn oracle_3d_cells_elastic() {
    case::<3>(Strategy::Cells, false);
}

#[test]
fn oracle_3d_cells_tc() {
    case::<3>(Strategy::Cells, true);
}

#[test]
fn oracle_3d_lists_elastic() {
    case::<3>(Strategy::NeighbourLists, false);
}

#[test]
fn oracle_3d_lists_tc() {
    case::<3>(Strategy::NeighbourLists, true);
}

#[test]
fn oracle_2d_cells_elastic() {
    case::<2>(Strategy::Cells, false);
}

#[test]
fn oracle_2d_cells_tc() {
    case::<2>(Strategy::Cells, true);
}

#[test]
fn oracle_2d_lists_elastic() {
    case::<2>(Strategy::NeighbourLists, false);
}

#[test]
fn oracle_2d_lists_tc() {
    case::<2>(Strategy::NeighbourLists, true);
}
