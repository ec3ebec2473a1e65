//! Analytic few-body cases: post-collision velocities equal Eq. (1) to
//! round-off, with and without the TC rule (an acceptance gate of the engine).
use hardsoft_core::{Engine, PeriodicBox, State, Target, Vector};
use hardsoft_ed::{EdConfig, EdEngine};

fn state<const D: usize>(l: f64, x: &[Vector<D>], v: &[Vector<D>]) -> State<D> {
    State {
        pbox: PeriodicBox::new(l),
        diameter: 1.0,
        mass: 1.0,
        time: 0.0,
        positions: x.to_vec(),
        velocities: v.to_vec(),
        meta: vec![],
    }
}

/// Eq. (1) written out independently of the engine.
fn eq1<const D: usize>(k: Vector<D>, v1: Vector<D>, v2: Vector<D>, r: f64) -> (Vector<D>, Vector<D>) {
    let q = k.dot(&(v1 - v2));
    (v1 - k * (0.5 * (1.0 + r) * q), v2 + k * (0.5 * (1.0 + r) * q))
}

/// Pair moving along x with impact parameter `b` (along y): relative
/// position (X, b), relative velocity (−u, 0). Contact at
/// `t = (X − √(σ² − b²))/u` with `k̂ = (√(σ² − b²), b)/σ` (no cancellation).
fn check_pair(b: f64, r: f64, across_boundary: bool) {
    let l = 10.0;
    let (x_gap, u) = (3.0, 1.7);
    let x1 = if across_boundary { Vector::<2>::new(9.0, 4.0) } else { Vector::<2>::new(2.0, 4.0) };
    let x2 = Vector::<2>::new((x1[0] + x_gap) % l, 4.0 + b);
    // The impact parameter as stored (4 + b rounds), and √(σ² − b²) without
    // cancellation.
    let b = x2[1] - x1[1];
    let s = ((1.0 - b) * (1.0 + b)).sqrt();
    let v1 = Vector::<2>::new(0.3 * u, 0.2);
    let v2 = Vector::<2>::new(-0.7 * u, 0.2);
    let mut ed = EdEngine::new(
        &state(l, &[x1, x2], &[v1, v2]),
        EdConfig { restitution: r, contact_time: 0.0, contact_stats: None },
    )
    .unwrap();
    let t_contact = (x_gap - s) / u;
    ed.advance(Target::Time(t_contact * 1.5)).unwrap();
    assert_eq!(ed.collisions(), 1, "b={b}");
    let (w1, w2) = eq1(Vector::<2>::new(s, b), v1, v2, r);
    let got = ed.state();
    // Round-off: positions carry a few ulp (~1e-15). The normal at contact
    // of a grazing pair is ill-conditioned: an error δ in the contact
    // geometry tilts k̂ by about δ/s² (s = √(σ² − b²)), so the bound is
    // round-off times that condition number (1e-14 for head-on pairs).
    let tol = 1e-14 * (1.0 / (s * s)).max(1.0);
    for (a, e) in [(got.velocities[0], w1), (got.velocities[1], w2)] {
        assert!((a - e).norm() < tol, "b={b} r={r} across={across_boundary}: {a:?} vs {e:?}");
    }
    // The tangential relative velocity is untouched, momentum exact.
    let k = Vector::<2>::new(s, b);
    let tang = |v: Vector<2>| v - k * k.dot(&v);
    assert!((tang(got.velocities[1] - got.velocities[0]) - tang(v2 - v1)).norm() < 1e-14);
    assert!((got.velocities[0] + got.velocities[1] - v1 - v2).norm() < 1e-15);
}

#[test]
fn head_on_oblique_grazing_and_periodic_pairs() {
    for r in [1.0, 0.9, 0.5, 0.0] {
        for b in [0.0, 0.5, 0.9, 1.0 - 1e-8] {
            check_pair(b, r, false);
            check_pair(b, r, true);
        }
    }
}

#[test]
fn grazing_miss_is_no_collision() {
    let x = [Vector::<3>::new(2.0, 4.0, 4.0), Vector::<3>::new(5.0, 5.0 + 1e-9, 4.0)];
    let v = [Vector::<3>::new(1.0, 0.0, 0.0), Vector::<3>::new(-1.0, 0.0, 0.0)];
    let mut ed =
        EdEngine::new(&state(10.0, &x, &v), EdConfig { restitution: 0.5, contact_time: 0.0, contact_stats: None })
            .unwrap();
    ed.advance(Target::Time(4.0)).unwrap();
    assert_eq!(ed.collisions(), 0);
}

/// Three particles on a line: A hits B at t = 1, then B (now at
/// `(1+r)/2`) hits C at `t = 1 + 1/((1+r)/2)`. That second collision is
/// elastic exactly when B's first collision lies within `t_c`.
fn tc_chain(contact_time: f64, mirrored: bool) -> (Vec<Vector<3>>, u64) {
    let r = 0.5;
    let sign = if mirrored { -1.0 } else { 1.0 };
    let c = 10.0;
    let x = [
        Vector::<3>::new(c - sign * 2.0, 5.0, 5.0),
        Vector::<3>::new(c, 5.0, 5.0),
        Vector::<3>::new(c + sign * 2.0, 5.0, 5.0),
    ];
    let v = [Vector::<3>::new(sign, 0.0, 0.0), Vector::<3>::zeros(), Vector::<3>::zeros()];
    let mut ed =
        EdEngine::new(&state(20.0, &x, &v), EdConfig { restitution: r, contact_time, contact_stats: None }).unwrap();
    ed.advance(Target::Time(4.0)).unwrap();
    assert_eq!(ed.collisions(), 2);
    (ed.state().velocities, ed.counters().tc_elastic)
}

#[test]
fn tc_rule_switches_restitution_off_within_contact_time() {
    let r: f64 = 0.5;
    let gap = 1.0 / (0.5 * (1.0 + r)); // time between the two collisions: 4/3
    for mirrored in [false, true] {
        let sign = if mirrored { -1.0 } else { 1.0 };
        // First collision, always inelastic: A keeps (1−r)/2, B gets (1+r)/2.
        let (a, b) = (0.5 * (1.0 - r), 0.5 * (1.0 + r));
        for (tc, elastic) in [(0.0, false), (0.5 * gap, false), (0.99 * gap, false), (1.01 * gap, true), (10.0, true)] {
            let (v, n_elastic) = tc_chain(tc, mirrored);
            let (vb, vc) = if elastic { (0.0, b) } else { (b * 0.5 * (1.0 - r), b * 0.5 * (1.0 + r)) };
            let expect = [a, vb, vc];
            for k in 0..3 {
                assert!(
                    (v[k][0] - sign * expect[k]).abs() < 1e-15,
                    "tc={tc} mirrored={mirrored} particle {k}: {:?}",
                    v[k]
                );
            }
            // TC never applies to the first collision: neither partner had
            // collided before.
            assert_eq!(n_elastic, u64::from(elastic), "tc={tc}");
        }
    }
}

#[test]
fn both_partners_count_in_the_tc_rule() {
    // B collides with A at t = 1; C, which never collided, then hits B.
    // Elastic because of B alone, whichever of the two carries the event.
    let x = [Vector::<2>::new(3.0, 5.0), Vector::<2>::new(5.0, 5.0), Vector::<2>::new(5.0, 8.0)];
    let v = [Vector::<2>::new(1.0, 0.0), Vector::<2>::zeros(), Vector::<2>::new(0.0, -1.0)];
    // B after the first collision moves at +0.75 in x; C falls in y and
    // meets it around t = 2.
    let mut ed =
        EdEngine::new(&state(20.0, &x, &v), EdConfig { restitution: 0.5, contact_time: 5.0, contact_stats: None })
            .unwrap();
    ed.advance(Target::Time(6.0)).unwrap();
    assert_eq!(ed.collisions(), 2);
    assert_eq!(ed.counters().tc_elastic, 1);
    let e = ed.kinetic_energy();
    let e_after_first = 0.5 * (0.25f64.powi(2) + 0.75f64.powi(2) + 1.0);
    assert!((e - e_after_first).abs() < 1e-14, "second collision must be elastic: {e} vs {e_after_first}");
}
