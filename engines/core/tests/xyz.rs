//! Extended-XYZ snapshots: a write–read round trip is exact, and the
//! header follows the grammar the ASE/OVITO readers parse (quoted nine-number
//! Lattice, Properties as name:type:columns triplets whose column count
//! matches every row, species a name ASE accepts).

use hardsoft_core::xyz::{parse_comment, parse_properties, Frame, Property, Snapshot};
use hardsoft_core::{PeriodicBox, State, Vector};

fn state<const D: usize>(n: usize, l: f64) -> State<D> {
    let mut seed = 12345u64;
    let mut next = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    State {
        pbox: PeriodicBox::new(l),
        diameter: 1.0,
        mass: 1.0,
        time: 12.345678901234567,
        positions: (0..n).map(|_| Vector::<D>::from_fn(|_, _| l * next())).collect(),
        velocities: (0..n).map(|_| Vector::<D>::from_fn(|_, _| next() - 0.5)).collect(),
        meta: Vec::new(),
    }
}

#[test]
fn round_trip_is_exact_in_2d_and_3d() {
    let s2 = state::<2>(50, 20.0);
    let rates: Vec<f64> = (0..50).map(|i| i as f64 / 7.0).collect();
    let snap = Snapshot::from_state(&s2, 3.25, &rates, &[("rate_window", "0.5".into())]);
    let back = Snapshot::from_text(&snap.to_text()).unwrap();
    assert_eq!(back, snap);
    assert_eq!(back.info, vec![("rate_window".to_string(), "0.5".to_string())]);
    for (i, p) in back.positions.iter().enumerate() {
        assert_eq!([p[0], p[1], p[2]], [s2.positions[i][0], s2.positions[i][1], 0.0]);
        assert_eq!(back.velocities[i][2], 0.0);
    }
    // 2D: a flat cell one diameter deep, not periodic in z.
    assert_eq!(back.lattice, [20.0, 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 1.0]);
    assert_eq!(back.pbc, [true, true, false]);
    let s3 = state::<3>(40, 9.0);
    let snap3 = Snapshot::from_state(&s3, 0.0, &[2.5; 40], &[]);
    let back3 = Snapshot::from_text(&snap3.to_text()).unwrap();
    assert_eq!(back3, snap3);
    assert_eq!(back3.lattice[8], 9.0);
    assert_eq!(back3.pbc, [true; 3]);
    assert_eq!(back3.positions[7], [s3.positions[7][0], s3.positions[7][1], s3.positions[7][2]]);
}

#[test]
fn header_follows_the_extxyz_grammar() {
    let snap = Snapshot::from_state(&state::<2>(3, 10.0), 1.5, &[0.0, 1.0, 2.0], &[]);
    let text = snap.to_text();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 2 + 3);
    assert_eq!(lines[0], "3");
    assert!(lines[1].starts_with("Lattice=\"10.0 0.0 0.0 0.0 10.0 0.0 0.0 0.0 1.0\" "), "{}", lines[1]);
    assert!(lines[1].contains(" Properties=species:S:1:pos:R:3:velo:R:3:collision_rate:R:1:radius:R:1 "));
    let pairs = parse_comment(lines[1]).unwrap();
    let keys: Vec<&str> = pairs.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["Lattice", "Properties", "time", "tau", "pbc", "diameter"]);
    // Every value is a bare number/word or a quoted list: nothing ASE's
    // key=value parser would split differently.
    for (k, v) in &pairs {
        let quoted = lines[1].contains(&format!("{k}=\"{v}\""));
        assert!(quoted || !v.contains(' '), "{k}={v}");
        if k != "Properties" {
            assert!(v.split_whitespace().all(|w| w.parse::<f64>().is_ok() || w == "T" || w == "F"), "{k}={v}");
        }
    }
    let props = parse_properties(&pairs[1].1).unwrap();
    let expect = |name: &str, kind, columns| Property { name: name.into(), kind, columns };
    assert_eq!(
        props,
        vec![
            expect("species", 'S', 1),
            expect("pos", 'R', 3),
            expect("velo", 'R', 3),
            expect("collision_rate", 'R', 1),
            expect("radius", 'R', 1)
        ]
    );
    let frame = Frame::parse(&text).unwrap();
    assert!(frame.rows.iter().all(|r| r.len() == 9 && r[0] == "X" && r[8] == "0.5"));
    assert_eq!(frame.value("tau"), Some("1.5"));
    assert_eq!(frame.value("time"), Some("12.345678901234567"));
}

/// A file written before the radius column reads with the radius from
/// `diameter=`.
#[test]
fn files_without_the_radius_column_still_read() {
    let snap = Snapshot::from_state(&state::<3>(4, 10.0), 1.5, &[0.0; 4], &[]);
    let text = snap.to_text();
    let mut old: Vec<String> = text.lines().map(str::to_string).collect();
    old[1] = old[1].replace(":radius:R:1", "");
    for row in old.iter_mut().skip(2) {
        let cut = row.rfind(' ').unwrap();
        row.truncate(cut);
    }
    let back = Snapshot::from_text(&(old.join("\n") + "\n")).unwrap();
    assert_eq!(back, snap);
}

#[test]
fn the_reader_refuses_broken_files() {
    let good = Snapshot::from_state(&state::<2>(3, 10.0), 1.5, &[0.0, 1.0, 2.0], &[]).to_text();
    let cases = [
        (good.replacen("3\n", "4\n", 1), "file ends after 3 of 4"),
        (good.replacen("collision_rate:R:1", "collision_rate:R:2", 1), "columns, Properties declares 10"),
        (good.replacen("Lattice=\"", "Lattice=", 1), "bad key"),
        (good.replacen("pbc=\"T T F\"", "pbc=\"T T F", 1), "unterminated quote"),
        (good.replacen(":R:3:velo", ":Q:3:velo", 1), "type `Q`"),
        (good.replacen("pbc=\"T T F\"", "pbc=\"T T\"", 1), "pbc must be three"),
        (good.replacen("tau=1.5", "tau=x", 1), "`tau` is not a number"),
        ("three\n".to_string(), "not a particle count"),
    ];
    for (text, fragment) in cases {
        let e = Snapshot::from_text(&text).unwrap_err().to_string();
        assert!(e.contains(fragment), "expected `{fragment}` in: {e}");
    }
}
