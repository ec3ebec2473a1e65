//! Every guard trips, and says why: a run that goes wrong stops with a
//! diagnosis instead of producing garbage.

use hardsoft_core::{Engine, EngineError, PeriodicBox, State, Target, Vector};
use hardsoft_md::stability::{amplification_matrix, stability_limit};
use hardsoft_md::{ContactLaw, MdConfig, MdEngine};

fn pair_state(length: f64, gap: f64, speed: f64) -> State<3> {
    // Head-on along x, centre of mass at rest, surfaces `gap` apart.
    let c = 0.5 * length;
    State {
        pbox: PeriodicBox::new(length),
        diameter: 1.0,
        mass: 1.0,
        time: 0.0,
        positions: vec![Vector::<3>::new(c - 0.5 * (1.0 + gap), c, c), Vector::<3>::new(c + 0.5 * (1.0 + gap), c, c)],
        velocities: vec![Vector::<3>::new(0.5 * speed, 0.0, 0.0), Vector::<3>::new(-0.5 * speed, 0.0, 0.0)],
        meta: vec![],
    }
}

fn config(contact_time: f64, restitution: f64, dt: f64) -> MdConfig {
    MdConfig { contact_time, restitution, dt, clamp: false, max_overlap: 0.5, contact_stats: false }
}

fn unphysical(e: EngineError) -> (f64, String) {
    match e {
        EngineError::Unphysical { time, detail } => (time, detail),
        other => panic!("expected Unphysical, got {other:?}"),
    }
}

#[test]
fn a_step_above_the_stability_limit_is_refused_with_the_limit() {
    let state = pair_state(8.0, 0.5, 1.0);
    for &r in &[1.0, 0.5, 0.1, 0.01] {
        let limit = stability_limit(r);
        // Just below the limit is accepted, just above refused: the guard
        // sits on the scheme's own bound, not on the undamped one.
        assert!(MdEngine::new(&state, config(1.0, r, 0.999 * limit)).is_ok(), "r = {r}");
        let e = MdEngine::new(&state, config(1.0, r, 1.001 * limit)).err().expect("refused");
        let msg = e.to_string();
        println!("r = {r}: {msg}");
        assert!(matches!(e, EngineError::Config(_)));
        assert!(msg.contains(&format!("dt_max = {:.6e} = {:.4} t_c", limit, limit)), "{msg}");
        assert!(msg.contains("stability limit"), "{msg}");
    }
}

#[test]
fn the_limit_comes_from_the_matrix_of_the_engines_own_step() {
    // Inside a contact the engine's step must be the linear map of
    // `amplification_matrix` on (relative position − σ, half-step relative
    // velocity). t_c = 1 makes the matrix's time unit the engine's.
    // Round-off: relative coordinates of size 1e-2 from positions of size
    // 4, so 1e-12 relative to the state's size.
    let (r, h) = (0.6, 0.07);
    let state = pair_state(8.0, -0.004, 0.05);
    let mut md = MdEngine::new(&state, config(1.0, r, h)).unwrap();
    let half = |md: &MdEngine<3>| {
        let (x, v, f) = (md.positions(), md.velocities(), md.forces());
        let dtfm = 0.5 * h / 1.0;
        // q = (x_1 − x_2)·x̂ + σ = −(overlap) along the pair axis, u = dq/dt.
        let q = x[0][0] - x[1][0] + 1.0;
        // v_{n−1/2} = v_n − (dt/2m) F_n, the velocity F_n was computed with.
        let u = (v[0][0] - dtfm * f[0][0]) - (v[1][0] - dtfm * f[1][0]);
        (q, u)
    };
    md.step().unwrap();
    for _ in 0..4 {
        let (q0, u0) = half(&md);
        md.step().unwrap();
        assert_eq!(md.open_contacts(), 1, "the pair must stay in contact for this check");
        let (q1, u1) = half(&md);
        let m = amplification_matrix(h, r);
        let (pq, pu) = (m[0][0] * q0 + m[0][1] * u0, m[1][0] * q0 + m[1][1] * u0);
        let scale = q0.abs() + u0.abs() * h;
        assert!((pq - q1).abs() < 1e-12 * (scale + 4.0 * 1e-3), "{pq} vs {q1}");
        assert!((pu - u1).abs() * h < 1e-12 * (scale + 4.0 * 1e-3), "{pu} vs {u1}");
    }
}

#[test]
fn an_overlap_beyond_max_overlap_stops_the_run_and_keeps_the_last_good_step() {
    // Peak overlap of a binary contact ≈ u t_c/π: here u = 0.3, t_c = 1,
    // r = 0.95, so ≈ 0.09 σ, well beyond max_overlap = 0.05.
    let state = pair_state(8.0, 0.02, 0.3);
    let mut cfg = config(1.0, 0.95, 0.02);
    cfg.max_overlap = 0.05;
    let mut md = MdEngine::new(&state, cfg).unwrap();
    let (time, detail) = unphysical(md.advance(Target::Time(10.0)).unwrap_err());
    println!("{detail}");
    assert!(detail.contains("particles 0 and 1 overlap by"), "{detail}");
    assert!(detail.contains("beyond max_overlap = 0.05"), "{detail}");
    assert!(detail.contains("Likely cause: velocities too high for this stiffness"), "{detail}");
    // The engine shows the last good step: one step before the failure,
    // with its overlap still within the limit.
    assert_eq!(md.time(), md.steps() as f64 * 0.02);
    assert!((time - (md.steps() + 1) as f64 * 0.02).abs() < 1e-15);
    let s = md.state();
    assert!(s.max_overlap() <= 0.05 && s.max_overlap() > 0.04, "{}", s.max_overlap());
    assert!(md.max_overlap_run() <= 0.05);
    // and refuses to go on.
    assert_eq!(unphysical(md.step().unwrap_err()).1, detail);
}

#[test]
fn an_overlap_from_a_too_large_step_is_blamed_on_the_step() {
    // At 0.95 of the limit, a fast approach overshoots deep into overlap in
    // one step; the diagnosis names the step.
    let r = 0.5;
    let dt = 0.95 * stability_limit(r);
    let state = pair_state(8.0, 0.01, 1.5);
    let mut md = MdEngine::new(&state, config(1.0, r, dt)).unwrap();
    let (_, detail) = unphysical(md.advance(Target::Time(5.0)).unwrap_err());
    println!("{detail}");
    assert!(detail.contains("beyond max_overlap = 0.5"), "{detail}");
    assert!(detail.contains("Likely cause: the step is too large"), "{detail}");
}

#[test]
fn a_non_finite_position_stops_the_run() {
    // A legal but absurd scene: t_c = 1e150, dt = t_c/10, speed 1e160, so
    // that the first drift x + dt·v overflows to infinity.
    let state = pair_state(8.0, 1.0, 2e160);
    let mut md = MdEngine::new(&state, config(1e150, 1.0, 1e149)).unwrap();
    let (time, detail) = unphysical(md.step().unwrap_err());
    println!("{detail}");
    assert!(detail.contains("non-finite position of particle 0"), "{detail}");
    assert!(detail.contains("Likely cause"), "{detail}");
    assert_eq!(time, 1e149);
    assert_eq!(md.steps(), 0);
    assert!(md.state().positions.iter().all(|x| x.iter().all(|c| c.is_finite())));
}

#[test]
fn a_non_finite_force_stops_the_run() {
    // k ≈ 9.3e307 (t_c = 2.3e-154, r = 1) and an approach that jumps from
    // a gap of 0.05 σ to an overlap of 0.9 σ in one step: k δ / r overflows.
    let tc = 2.3e-154;
    let dt = tc / 50.0;
    let state = pair_state(8.0, 0.05, 0.95 / dt);
    let mut cfg = config(tc, 1.0, dt);
    cfg.max_overlap = 0.95;
    let law = ContactLaw::new(tc, 1.0, 1.0, false).unwrap();
    assert!(law.stiffness().is_finite() && law.stiffness() > 9e307);
    let mut md = MdEngine::new(&state, cfg).unwrap();
    let (_, detail) = unphysical(md.step().unwrap_err());
    println!("{detail}");
    assert!(detail.contains("non-finite contact force between particles 0 and 1"), "{detail}");
    assert_eq!(md.steps(), 0);
}

#[test]
fn bad_configurations_are_refused_with_a_reason() {
    let state = pair_state(8.0, 0.5, 1.0);
    let msg = |c: MdConfig| MdEngine::new(&state, c).err().expect("refused").to_string();
    assert!(msg(config(1.0, 0.0, 0.01)).contains("overdamped"));
    assert!(msg(config(1.0, 1.1, 0.01)).contains("negative damping"));
    let mut c = config(1.0, 0.9, 0.01);
    c.max_overlap = 1.0;
    assert!(msg(c).contains("max_overlap"));
    // A box of 2σ would let a pair meet through two images at once.
    let small = pair_state(2.0, 0.0, 1.0);
    let e = MdEngine::new(&small, config(1.0, 0.9, 0.01)).err().unwrap().to_string();
    assert!(e.contains("not above 2σ"), "{e}");
    // An initial overlap beyond the limit is refused before any step.
    let deep = pair_state(8.0, -0.6, 0.0);
    let e = MdEngine::new(&deep, config(1.0, 0.9, 0.01)).err().unwrap();
    let (_, detail) = unphysical(e);
    assert!(detail.starts_with("initial state: particles 0 and 1 overlap by 0.6000 σ"), "{detail}");
}
