//! The Nav2 map files: a small PGM + YAML written by hand, read to the cells Nav2's rules give
//! (worked out by hand below), each bad input refused at its place, and what is written read back.

use std::path::{Path, PathBuf};

use localization::map::{self, Bounds, FREE, MapError, OCCUPIED, UNKNOWN};
use msgs::{Point2, Pose2};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("forkflow-loc-map-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A 3 × 2 image, top row first: `0 255 205` over `128 254 80`.
const P2: &str = "P2\n# hand-made\n3 2\n255\n0 255 205\n128 254 80\n";

fn yaml(extra: &str) -> String {
    format!(
        "image: m.pgm\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )
}

fn load(dir: &Path, yaml_text: &str, image: &[u8]) -> Result<localization::OccupancyMap, MapError> {
    std::fs::write(dir.join("m.pgm"), image).unwrap();
    std::fs::write(dir.join("m.yaml"), yaml_text).unwrap();
    map::load(&dir.join("m.yaml"))
}

#[test]
fn a_hand_made_map_reads_to_the_cells_of_nav2s_rules() {
    let dir = scratch("good");
    // occ = 1 − v/255: 0 → 1 (> 0.65: occupied); 255 → 0 (free); 205 → 50/255 = 0.19608, not
    // below 0.196 (unknown); 128 → 0.498 (unknown); 254 → 0.0039 (free); 80 → 0.686 (occupied).
    // Image row 0 is the map's top row (iy = 1).
    let m = load(&dir, &yaml(""), P2.as_bytes()).unwrap();
    assert_eq!((m.width(), m.height(), m.resolution_m()), (3, 2, 0.5));
    assert_eq!(m.origin(), Pose2::new(1.0, 2.0, 0.0));
    assert_eq!(
        m.cells(),
        &[UNKNOWN, FREE, OCCUPIED, OCCUPIED, FREE, UNKNOWN]
    );
    // The top-left pixel (black) is the cell at the lowest x, highest y.
    assert_eq!(m.cell_of(Point2::new(1.1, 2.9)), Some((0, 1)));
    assert_eq!(m.get(0, 1), Some(OCCUPIED));

    // The same pixels in binary: the same map.
    let mut p5 = b"P5\n3 2\n255\n".to_vec();
    p5.extend_from_slice(&[0, 255, 205, 128, 254, 80]);
    assert_eq!(load(&dir, &yaml(""), &p5).unwrap(), m);

    // negate: occ = v/255: 0 free, 255 occupied, 205 → 0.804 occupied, 128 → 0.502 unknown,
    // 254 occupied, 80 → 0.314 unknown. `negate: true` means the same as `negate: 1`.
    let negated = yaml("").replace("negate: 0", "negate: 1");
    let n = load(&dir, &negated, P2.as_bytes()).unwrap();
    assert_eq!(
        n.cells(),
        &[UNKNOWN, OCCUPIED, UNKNOWN, FREE, OCCUPIED, OCCUPIED]
    );
    let negated = yaml("").replace("negate: 0", "negate: true");
    assert_eq!(load(&dir, &negated, P2.as_bytes()).unwrap(), n);

    // scale: between the thresholds rint((occ − 0.196) / 0.454 · 100): 205 → 0.0172 → 0,
    // 128 → (127/255 − 0.196) / 0.454 · 100 = 66.53 → 67.
    let s = load(&dir, &yaml("mode: scale\n"), P2.as_bytes()).unwrap();
    assert_eq!(s.cells(), &[67, FREE, OCCUPIED, OCCUPIED, FREE, 0]);

    // raw: the value itself when 0..=100, else unknown.
    let r = load(&dir, &yaml("mode: raw\n"), P2.as_bytes()).unwrap();
    assert_eq!(r.cells(), &[UNKNOWN, UNKNOWN, 80, 0, UNKNOWN, UNKNOWN]);

    // A 16-bit P2 keeps the same shades: maxval 1000, 196 → occ 0.804 (occupied).
    let wide = "P2 1 1 1000\n196\n";
    let w = load(&dir, &yaml(""), wide.as_bytes()).unwrap();
    assert_eq!(w.cells(), &[OCCUPIED]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The error of `yaml_text` with the good image, as shown, and its first diagnostic.
fn yaml_error(dir: &Path, yaml_text: &str) -> (String, config::Diagnostic) {
    let e = load(dir, yaml_text, P2.as_bytes()).expect_err("accepted");
    let MapError::Yaml(d) = &e else {
        panic!("not a YAML error: {e}")
    };
    (e.to_string(), d.0[0].clone())
}

#[test]
fn every_bad_yaml_is_located() {
    let dir = scratch("yaml");
    let file = dir.join("m.yaml").display().to_string();
    let at = |d: &config::Diagnostic| (d.line, d.column);

    // Resolution ≤ 0: at its value (line 2, after `resolution: `).
    let (shown, d) = yaml_error(&dir, &yaml("").replace("0.5", "0"));
    assert_eq!(at(&d), (2, 13), "{shown}");
    assert!(
        shown.starts_with(&format!("{file}:2:13: `resolution` must be finite and > 0")),
        "{shown}"
    );
    let (_, d) = yaml_error(&dir, &yaml("").replace("0.5", "-0.05"));
    assert_eq!(d.line, 2);

    // Origin of two numbers.
    let (shown, d) = yaml_error(&dir, &yaml("").replace("[1.0, 2.0, 0.0]", "[1.0, 2.0]"));
    assert_eq!(d.line, 3, "{shown}");
    assert!(
        d.message.contains("[x, y, yaw], 3 numbers, not 2"),
        "{shown}"
    );

    // A missing key: origin, then resolution.
    let no_origin = yaml("").replace("origin: [1.0, 2.0, 0.0]\n", "");
    let (shown, d) = yaml_error(&dir, &no_origin);
    assert!(d.message.contains("missing field `origin`"), "{shown}");
    assert!(
        d.line >= 1 && shown.starts_with(&format!("{file}:")),
        "{shown}"
    );
    let (shown, _) = yaml_error(&dir, &yaml("").replace("resolution: 0.5\n", ""));
    assert!(shown.contains("missing field `resolution`"), "{shown}");

    // A wrong type, a misspelt key, an unknown mode, thresholds the wrong way round.
    let (shown, d) = yaml_error(&dir, &yaml("").replace("0.5", "fine"));
    assert_eq!(d.line, 2, "{shown}");
    let (shown, d) = yaml_error(&dir, &yaml("mdoe: raw\n"));
    assert_eq!(d.line, 7, "{shown}");
    assert!(d.message.contains("unknown field `mdoe`"), "{shown}");
    let (shown, d) = yaml_error(&dir, &yaml("mode: binary\n"));
    assert_eq!(at(&d), (7, 7), "{shown}");
    assert!(d.message.contains("unknown `mode` `binary`"), "{shown}");
    let (shown, d) = yaml_error(
        &dir,
        &yaml("").replace("free_thresh: 0.196", "free_thresh: 0.9"),
    );
    assert_eq!(d.line, 6, "{shown}");
    assert!(
        d.message.contains("must not exceed `occupied_thresh`"),
        "{shown}"
    );
    let (shown, d) = yaml_error(&dir, &yaml("").replace("negate: 0", "negate: maybe"));
    assert_eq!(d.line, 4, "{shown}");

    // Several problems at once: every one reported.
    let e = load(
        &dir,
        &yaml("mode: binary\n").replace("0.5", "0"),
        P2.as_bytes(),
    )
    .unwrap_err();
    let MapError::Yaml(all) = &e else {
        panic!("{e}")
    };
    assert_eq!(
        all.0.iter().map(|d| d.line).collect::<Vec<_>>(),
        vec![2, 7],
        "{e}"
    );

    // Broken YAML syntax: located.
    let (shown, d) = yaml_error(&dir, "image: m.pgm\norigin: [1, 2\nresolution: 1\n");
    assert!(d.line >= 2, "{shown}");

    // The image missing: said where the YAML names it.
    std::fs::write(dir.join("m.yaml"), yaml("").replace("m.pgm", "gone.pgm")).unwrap();
    let e = map::load(&dir.join("m.yaml")).unwrap_err();
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{file}:1:8: cannot read the map's image")),
        "{shown}"
    );
    assert!(shown.contains("gone.pgm"), "{shown}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The error of the good YAML with `image`, as shown, and its diagnostic.
fn image_error(dir: &Path, image: &[u8]) -> (String, config::Diagnostic) {
    let e = load(dir, &yaml(""), image).expect_err("accepted");
    let MapError::Image(d) = &e else {
        panic!("not an image error: {e}")
    };
    (e.to_string(), d.clone())
}

#[test]
fn every_bad_image_is_located() {
    let dir = scratch("pgm");
    let file = dir.join("m.pgm").display().to_string();
    // A header token that is not a number: line 2, column 3.
    let (shown, d) = image_error(&dir, b"P5\n3 x\n255\n");
    assert_eq!((d.line, d.column), (2, 3), "{shown}");
    assert!(
        shown.starts_with(&format!(
            "{file}:2:3: PGM height must be a whole number, got `x`"
        )),
        "{shown}"
    );
    // A zero width, a maxval too big, a header cut short.
    let (shown, d) = image_error(&dir, b"P2\n0 2\n255\n");
    assert_eq!((d.line, d.column), (2, 1), "{shown}");
    let (shown, _) = image_error(&dir, b"P2 1 1 70000\n0\n");
    assert!(shown.contains("maxval must be 1 to 65535"), "{shown}");
    let (shown, _) = image_error(&dir, b"P5 3 2");
    assert!(shown.contains("header ends before its maxval"), "{shown}");
    // Not a PGM at all.
    let (shown, _) = image_error(&dir, b"P6\n3 2\n255\n");
    assert!(
        shown.contains("not a PGM image: it starts with `P6`"),
        "{shown}"
    );
    let (shown, _) = image_error(&dir, b"\x89PNG\r\n\x1a\n");
    assert!(shown.contains("only PGM images"), "{shown}");
    let (shown, _) = image_error(&dir, b"");
    assert!(shown.contains("empty file"), "{shown}");
    // The size does not match the data: binary short and long, ASCII short and long.
    let mut p5 = b"P5\n3 2\n255\n".to_vec();
    p5.extend_from_slice(&[1, 2, 3, 4, 5]);
    let (shown, _) = image_error(&dir, &p5);
    assert!(
        shown.contains("needs 6 bytes of data after its header (byte 11 on), the file has 5"),
        "{shown}"
    );
    p5.extend_from_slice(&[6, 7]);
    let (shown, _) = image_error(&dir, &p5);
    assert!(shown.contains("the file has 7"), "{shown}");
    let (shown, d) = image_error(&dir, b"P2\n3 2\n255\n0 1 2\n3 4\n");
    assert!(shown.contains("needs 6 values, the file has 5"), "{shown}");
    assert_eq!(d.line, 6, "{shown}");
    let (shown, d) = image_error(&dir, b"P2\n3 2\n255\n0 1 2\n3 4 5 6\n");
    assert_eq!((d.line, d.column), (5, 7), "{shown}");
    // A pixel above maxval, a pixel that is not a number.
    let (shown, d) = image_error(&dir, b"P2\n3 2\n100\n0 1 2\n3 101 5\n");
    assert_eq!((d.line, d.column), (5, 3), "{shown}");
    let (shown, _) = image_error(&dir, b"P2\n3 2\n255\n0 1 2\n3 -4 5\n");
    assert!(shown.contains("got `-4`"), "{shown}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rasterised_world_is_written_and_read_back() {
    let dir = scratch("export");
    // A 2 m × 1 m box of walls, in a map with 0.5 m of margin, at 0.1 m.
    let c = [
        Point2::new(0.0, 0.0),
        Point2::new(2.0, 0.0),
        Point2::new(2.0, 1.0),
        Point2::new(0.0, 1.0),
    ];
    let walls: Vec<_> = (0..4).map(|i| (c[i], c[(i + 1) % 4])).collect();
    let b = Bounds::around(&walls, 0.5).unwrap();
    let mut m = map::export(&walls, b, 0.1, &dir.join("site.yaml")).unwrap();
    assert_eq!((m.width(), m.height()), (30, 20));
    assert_eq!(m.origin(), Pose2::new(-0.5, -0.5, 0.0));
    // The wall y = 0 runs through row 5 (y from 0.0 to 0.1), x from column 5 to 25 (x = 2.0
    // is the first point of column 25); inside and outside the box is free.
    assert!((5..=25).all(|ix| m.get(ix, 5) == Some(OCCUPIED)));
    assert_eq!(m.get(4, 5), Some(FREE));
    assert_eq!(m.get(12, 8), Some(FREE));
    // An unknown cell and an intermediate value survive as unknown, the rest as they were.
    m.set(0, 0, UNKNOWN);
    m.set(1, 0, 40);
    map::write(&m, &dir.join("site.yaml")).unwrap();
    let text = std::fs::read_to_string(dir.join("site.yaml")).unwrap();
    assert!(
        text.contains("image: site.pgm") && text.contains("free_thresh: 0.196"),
        "{text}"
    );
    let back = map::load(&dir.join("site.yaml")).unwrap();
    assert_eq!((back.width(), back.height()), (m.width(), m.height()));
    assert_eq!(back.origin(), m.origin());
    for (i, (&a, &b)) in m.cells().iter().zip(back.cells()).enumerate() {
        let want = if a == 40 { UNKNOWN } else { a };
        assert_eq!(b, want, "cell {i}");
    }
    assert!(matches!(
        map::write(&m, &dir.join("missing/site.yaml")),
        Err(MapError::Write { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}
