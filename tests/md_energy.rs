//! `md.csv`'s `E_total = (K + U)/K(0)` at r = 1: conserved to the
//! integrator's order, while the kinetic `E` alone misses the energy the
//! springs hold. About 40 s.
mod common;

use std::path::Path;

/// RMS over the replicas' samples of `E_total − 1` and of `E − 1`.
fn rms_deviation(dir: &Path, replicas: usize) -> (f64, f64) {
    let (mut total, mut kinetic, mut n) = (0.0, 0.0, 0usize);
    for k in 0..replicas {
        let text = std::fs::read_to_string(dir.join(format!("replicas/{k}/md.csv"))).expect("md.csv");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name} column"));
        let (ie, it) = (col("E"), col("E_total"));
        for (row, line) in lines.enumerate() {
            let cells: Vec<f64> = line.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect();
            if row == 0 {
                // The shared start has no overlaps: U(0) = 0.
                assert_eq!(cells[it], 1.0, "E_total(0)");
            }
            total += (cells[it] - 1.0).powi(2);
            kinetic += (cells[ie] - 1.0).powi(2);
            n += 1;
        }
    }
    ((total / n as f64).sqrt(), (kinetic / n as f64).sqrt())
}

#[test]
fn total_energy_is_conserved_to_the_integrators_order_at_r_1() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let replicas = 8;
    let mut rms = Vec::new();
    for steps in [25.0, 50.0, 100.0] {
        // 3D, ν = 0.25, elastic, t_c = 0.1 t_E(0): about 1.6 % of the energy
        // sits in the springs at any time.
        let scene = common::scene(
            3,
            256,
            0.25,
            1.0,
            5,
            &format!(
                "engines = [\"md\"]\nreplicas = {replicas}\n[stop]\ncollisions = 2000\n[md]\ntau_c0 = 0.1\n\
                 steps_per_contact = {steps}\n[output]\nsamples = 41\nspacing = \"linear\"\n"
            ),
        );
        std::fs::write(tmp.path().join("s.toml"), scene).expect("scene");
        let out = format!("r{steps}");
        let o = common::hardsoft(tmp.path(), &["run", "s.toml", "--out", &out, "--quiet"]);
        assert!(o.status.success(), "{}", common::text(&o));
        rms.push(rms_deviation(&tmp.path().join(&out), replicas));
    }
    eprintln!("RMS of E_total − 1 and E − 1 at t_c/dt = 25, 50, 100: {rms:?}");
    // Velocity Verlet is second order where the force is smooth; contacts
    // that open or close between steps add a first-order part (the
    // md-binary gate's restitution error). Measured: exponent 1.67 over
    // t_c/dt = 25 to 100 (1.93 over 25 to 200 with 500 particles). A
    // first-order error would give 1.
    let order = (rms[0].0 / rms[2].0).log2() / 2.0;
    assert!(order > 1.3, "E_total's error falls as dt^{order:.2} (RMS {rms:?})");
    // The kinetic E misses the springs' share (about 1.7 %); E_total at
    // t_c/dt = 100 is more than 50 times closer to 1 (measured 139).
    assert!(rms[2].0 * 50.0 < rms[2].1, "E_total {:.2e} against E {:.2e}", rms[2].0, rms[2].1);
}
