//! The beam-direction table: the angles of a scan's beams, kept between scans of one geometry.

use msgs::{BeamDirections, LaserScan, zeroed_box};

fn scan(angle_min: f32, increment: f32, beams: usize) -> Box<LaserScan> {
    let mut s = zeroed_box::<LaserScan>();
    s.angle_min = angle_min;
    s.angle_increment = increment;
    s.ranges.resize(beams, 1.0).unwrap();
    s
}

#[test]
fn each_beam_points_where_its_angle_says() {
    let mut t = BeamDirections::default();
    // −90°, −45°, 0°, 45°, 90°.
    let s = scan(-std::f32::consts::FRAC_PI_2, std::f32::consts::FRAC_PI_4, 5);
    let d = t.of(&s).to_vec();
    assert_eq!(d.len(), 5);
    let h = std::f64::consts::FRAC_1_SQRT_2;
    let want = [(-1.0, 0.0), (-h, h), (0.0, 1.0), (h, h), (1.0, 0.0)];
    for (i, ((s, c), (ws, wc))) in d.iter().zip(want).enumerate() {
        assert!(
            (s - ws).abs() < 1e-7 && (c - wc).abs() < 1e-7,
            "beam {i}: {s} {c}"
        );
    }
    // The same as computing it beam by beam, bit for bit.
    for (i, &(s, c)) in d.iter().enumerate() {
        let a = f64::from(-std::f32::consts::FRAC_PI_2)
            + i as f64 * f64::from(std::f32::consts::FRAC_PI_4);
        assert_eq!(
            (s.to_bits(), c.to_bits()),
            (a.sin().to_bits(), a.cos().to_bits())
        );
    }
}

#[test]
fn another_geometry_gets_its_own_table() {
    let mut t = BeamDirections::default();
    assert_eq!(t.of(&scan(0.0, 0.1, 3)).len(), 3);
    // Other ranges, same angles: the same table.
    let mut again = scan(0.0, 0.1, 3);
    again.ranges.clear();
    again.ranges.resize(3, 7.0).unwrap();
    assert_eq!(t.of(&again)[2], (2.0 * f64::from(0.1f32)).sin_cos());
    // More beams, another increment, another start.
    assert_eq!(t.of(&scan(0.0, 0.1, 4)).len(), 4);
    let inc = 0.2f32;
    assert_eq!(t.of(&scan(0.0, inc, 4))[1], f64::from(inc).sin_cos());
    assert_eq!(t.of(&scan(1.0, inc, 4))[0], 1.0f64.sin_cos());
    assert!(t.of(&scan(1.0, inc, 0)).is_empty());
}
