//! Nav2 `map_server` map files: the YAML of metadata and the image it names.
//!
//! ```yaml
//! image: site.pgm            # relative to this file (or absolute)
//! resolution: 0.05           # m per cell, > 0
//! origin: [-10.0, -5.0, 0.0] # x, y, yaw of the image's lower-left pixel, map frame
//! negate: 0                  # 0/1 or false/true: white is occupied when set
//! occupied_thresh: 0.65
//! free_thresh: 0.196
//! mode: trinary              # optional: trinary (default), scale or raw
//! ```
//!
//! The rules are those of `nav2_map_server`'s `map_io.cpp` (`loadMapYaml`, `loadMapFromFile`):
//! every key but `mode` is required; a pixel's shade is `value / maxval`, its occupancy
//! `occ = 1 − shade` (`shade` when `negate`); then
//!
//! - **trinary**: `occ > occupied_thresh` → 100, `occ < free_thresh` → 0, else −1;
//! - **scale**: the same two ends, and in between `rint((occ − free) / (occupied − free) · 100)`
//!   (a PGM has no alpha channel, so no pixel is transparent);
//! - **raw**: `round(shade · 255)` if it is 0…100, else −1 (`negate` and the thresholds unused).
//!
//! Image row 0 (the top) is the map's last row (the highest y). Unlike Nav2, which ignores them,
//! unknown keys are refused (a misspelt `mode` would otherwise silently fall back to trinary),
//! and so are thresholds outside `[0, 1]` or `free_thresh > occupied_thresh`. Every refusal is
//! located: `file:line:column` in the YAML, the file (and line and column in a header or a P2
//! image) in the image.

use std::fmt;
use std::path::{Path, PathBuf};

use config::{Diagnostic, Diagnostics, Location, Source, Spanned};
use msgs::Pose2;
use serde::Deserialize;
use serde::de::{self, Visitor};

use super::pgm::{self, Pgm};
use super::{FREE, OCCUPIED, OccupancyMap, UNKNOWN};

/// How image values become occupancy (Nav2's `MapMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MapMode {
    /// Occupied, free or unknown by the two thresholds.
    #[default]
    Trinary,
    /// As trinary at the ends, a percentage between the thresholds.
    Scale,
    /// The pixel value is the occupancy percentage (0…100, else unknown).
    Raw,
}

impl MapMode {
    /// The name in a map file.
    pub fn name(self) -> &'static str {
        match self {
            MapMode::Trinary => "trinary",
            MapMode::Scale => "scale",
            MapMode::Raw => "raw",
        }
    }
}

/// A map file's metadata, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct MapYaml {
    /// The image as the file names it.
    pub image: String,
    /// Side of a cell, m.
    pub resolution_m: f64,
    /// Pose of the image's lower-left pixel in the map frame.
    pub origin: Pose2,
    /// White is occupied (and black free) when set.
    pub negate: bool,
    /// Occupancy above which a cell is occupied.
    pub occupied_thresh: f64,
    /// Occupancy below which a cell is free.
    pub free_thresh: f64,
    /// How values become occupancy.
    pub mode: MapMode,
}

/// Why a map could not be read or written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    /// The YAML: every problem found, each at its `file:line:column`.
    #[error("{0}")]
    Yaml(Diagnostics),
    /// The image: unreadable, not a PGM, a bad header, a size that does not match its data.
    #[error("{0}")]
    Image(Diagnostic),
    /// The image's size against the map's limits ([`super::GridError`]).
    #[error("{file}: {error}")]
    Grid {
        /// The image file.
        file: String,
        /// What is wrong.
        error: super::GridError,
    },
    /// A file could not be written.
    #[error("{file}: cannot write: {message}")]
    Write {
        /// The file.
        file: String,
        /// The system's reason.
        message: String,
    },
}

impl MapError {
    /// The first located problem, for a caller that reports one (an operator's factory).
    pub fn first(&self) -> Option<&Diagnostic> {
        match self {
            MapError::Yaml(d) => d.0.first(),
            MapError::Image(d) => Some(d),
            _ => None,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMapYaml {
    image: Spanned<String>,
    resolution: Spanned<f64>,
    origin: Spanned<Vec<f64>>,
    negate: Spanned<Negate>,
    occupied_thresh: Spanned<f64>,
    free_thresh: Spanned<f64>,
    #[serde(default)]
    mode: Option<Spanned<String>>,
}

/// `negate`: an integer (non-zero is set) or a boolean, as Nav2 takes it.
#[derive(Debug, Clone, Copy)]
struct Negate(bool);

impl<'de> Deserialize<'de> for Negate {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Negate;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("0, 1, false or true")
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<Negate, E> {
                Ok(Negate(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Negate, E> {
                Ok(Negate(v != 0))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Negate, E> {
                Ok(Negate(v != 0))
            }
        }
        d.deserialize_any(V)
    }
}

/// Parses and checks a map YAML held in `src`; every problem is returned, located.
pub fn parse_yaml(src: &Source) -> Result<MapYaml, Diagnostics> {
    parse_located(src).map(|(m, _)| m)
}

/// [`parse_yaml`], with where the file names its image.
fn parse_located(src: &Source) -> Result<(MapYaml, Location), Diagnostics> {
    let raw: RawMapYaml = src.parse()?;
    let mut errors = Vec::new();
    let mut bad = |loc: Location, msg: String| errors.push(src.error_at(loc, msg));
    if raw.image.value.trim().is_empty() {
        bad(
            raw.image.referenced,
            "`image` is empty: name the map's image file".into(),
        );
    }
    let res = raw.resolution.value;
    if !(res.is_finite() && res > 0.0) {
        bad(
            raw.resolution.referenced,
            format!("`resolution` must be finite and > 0 m per cell, got {res}"),
        );
    }
    let o = &raw.origin.value;
    if o.len() != 3 {
        bad(
            raw.origin.referenced,
            format!("`origin` must be [x, y, yaw], 3 numbers, not {}", o.len()),
        );
    } else if o.iter().any(|v| !v.is_finite()) {
        bad(raw.origin.referenced, "`origin` must be finite".into());
    }
    for (name, t) in [
        ("occupied_thresh", &raw.occupied_thresh),
        ("free_thresh", &raw.free_thresh),
    ] {
        if !(0.0..=1.0).contains(&t.value) {
            bad(
                t.referenced,
                format!("`{name}` must be within [0, 1], got {}", t.value),
            );
        }
    }
    if raw.free_thresh.value > raw.occupied_thresh.value {
        bad(
            raw.free_thresh.referenced,
            format!(
                "`free_thresh` ({}) must not exceed `occupied_thresh` ({})",
                raw.free_thresh.value, raw.occupied_thresh.value
            ),
        );
    }
    let mode = match &raw.mode {
        None => MapMode::Trinary,
        Some(m) => match m.value.as_str() {
            "trinary" => MapMode::Trinary,
            "scale" => MapMode::Scale,
            "raw" => MapMode::Raw,
            other => {
                bad(
                    m.referenced,
                    format!("unknown `mode` `{other}`: trinary, scale or raw"),
                );
                MapMode::Trinary
            }
        },
    };
    if !errors.is_empty() {
        return Err(Diagnostics(errors));
    }
    let image_at = raw.image.referenced;
    Ok((
        MapYaml {
            image: raw.image.value,
            resolution_m: res,
            origin: Pose2::new(o[0], o[1], o[2]),
            negate: raw.negate.value.0,
            occupied_thresh: raw.occupied_thresh.value,
            free_thresh: raw.free_thresh.value,
            mode,
        },
        image_at,
    ))
}

/// The occupancy of one pixel value by Nav2's rules for `meta`.
pub fn occupancy(meta: &MapYaml, value: u16, maxval: u16) -> i8 {
    let shade = f64::from(value) / f64::from(maxval.max(1));
    let occ = if meta.negate { shade } else { 1.0 - shade };
    let (hi, lo) = (meta.occupied_thresh, meta.free_thresh);
    match meta.mode {
        MapMode::Trinary => {
            if hi < occ {
                OCCUPIED
            } else if occ < lo {
                FREE
            } else {
                UNKNOWN
            }
        }
        MapMode::Scale => {
            if hi < occ {
                OCCUPIED
            } else if occ < lo {
                FREE
            } else if hi > lo {
                // C's rint: to nearest, ties to even.
                ((occ - lo) / (hi - lo) * 100.0).round_ties_even() as i8
            } else {
                UNKNOWN
            }
        }
        MapMode::Raw => {
            let v = (shade * 255.0).round();
            if (0.0..=100.0).contains(&v) {
                v as i8
            } else {
                UNKNOWN
            }
        }
    }
}

/// The map of `meta` and its image (`image_name` for errors).
pub fn from_image(meta: &MapYaml, image: &Pgm, image_name: &str) -> Result<OccupancyMap, MapError> {
    let (w, h) = (image.width, image.height);
    let mut cells = vec![UNKNOWN; image.pixels.len()];
    for (row, line) in image.pixels.chunks_exact(w.max(1) as usize).enumerate() {
        // Image row 0 is the top: the map's last row.
        let iy = h as usize - 1 - row;
        for (ix, &p) in line.iter().enumerate() {
            cells[iy * w as usize + ix] = occupancy(meta, p, image.maxval);
        }
    }
    OccupancyMap::from_cells(w, h, meta.resolution_m, meta.origin, cells).map_err(|error| {
        MapError::Grid {
            file: image_name.to_string(),
            error,
        }
    })
}

/// The image file `meta` names, resolved against the folder of the YAML at `yaml_path`.
pub fn image_path(yaml_path: &Path, meta: &MapYaml) -> PathBuf {
    let p = Path::new(&meta.image);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        yaml_path
            .parent()
            .map(|d| d.join(p))
            .unwrap_or_else(|| p.to_path_buf())
    }
}

/// Reads a Nav2 map: the YAML at `yaml_path` and the PGM image it names.
pub fn load(yaml_path: &Path) -> Result<OccupancyMap, MapError> {
    let src = Source::read(yaml_path).map_err(|d| MapError::Yaml(d.into()))?;
    let (meta, image_at) = parse_located(&src).map_err(MapError::Yaml)?;
    let image = image_path(yaml_path, &meta);
    let name = image.display().to_string();
    // An unreadable image is reported where the YAML names it.
    let bytes = std::fs::read(&image).map_err(|e| {
        MapError::Yaml(
            src.error_at(image_at, format!("cannot read the map's image {name}: {e}"))
                .into(),
        )
    })?;
    let pgm = pgm::parse(&name, &bytes).map_err(MapError::Image)?;
    from_image(&meta, &pgm, &name)
}

/// Nav2's trinary pixel for a cell: 0 (black) occupied, 254 free, 205 unknown, with the
/// thresholds [`write`] puts in the YAML (`map_io.cpp`'s `tryWriteMapToFile`).
fn trinary_pixel(cell: i8) -> u8 {
    /// `rint(free_thresh · 100)` and `rint(occupied_thresh · 100)` of [`WRITE_FREE_THRESH`] and
    /// [`WRITE_OCCUPIED_THRESH`].
    const FREE_INT: i8 = 20;
    const OCCUPIED_INT: i8 = 65;
    if !(0..=100).contains(&cell) {
        205
    } else if cell <= FREE_INT {
        254
    } else if cell >= OCCUPIED_INT {
        0
    } else {
        205
    }
}

/// `occupied_thresh` of a map [`write`] writes (Nav2's default).
pub const WRITE_OCCUPIED_THRESH: f64 = 0.65;
/// `free_thresh` of a map [`write`] writes: 0.196 (ROS's classic value) rather than Nav2's saver
/// default 0.25, because the unknown pixel 205 has `occ = 50/255 ≈ 0.19608`, which 0.25 would
/// read back as free.
pub const WRITE_FREE_THRESH: f64 = 0.196;

/// Writes `map` as a Nav2 map: the YAML at `yaml_path` and, beside it, the trinary 8-bit P5
/// image with the YAML's stem and `.pgm` (`site.yaml` → `site.pgm`). [`load`] reads it back to
/// the same free, occupied and unknown cells (values strictly between 20 and 65 become unknown).
pub fn write(map: &OccupancyMap, yaml_path: &Path) -> Result<(), MapError> {
    let stem = yaml_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "map".to_string());
    let image_name = format!("{stem}.pgm");
    let image = yaml_path.with_file_name(&image_name);
    let (w, h) = (map.width() as usize, map.height() as usize);
    let mut pixels = vec![205u8; w * h];
    for (row, out) in pixels.chunks_exact_mut(w).enumerate() {
        let iy = h - 1 - row;
        for (o, &c) in out.iter_mut().zip(&map.cells()[iy * w..(iy + 1) * w]) {
            *o = trinary_pixel(c);
        }
    }
    let o = map.origin();
    let yaml = format!(
        "image: {image_name}\nmode: trinary\nresolution: {}\norigin: [{}, {}, {}]\nnegate: 0\noccupied_thresh: {WRITE_OCCUPIED_THRESH}\nfree_thresh: {WRITE_FREE_THRESH}\n",
        map.resolution_m(),
        o.x,
        o.y,
        o.yaw
    );
    let put = |path: &Path, bytes: &[u8]| {
        std::fs::write(path, bytes).map_err(|e| MapError::Write {
            file: path.display().to_string(),
            message: e.to_string(),
        })
    };
    put(&image, &pgm::encode_p5(map.width(), map.height(), &pixels))?;
    put(yaml_path, yaml.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(mode: MapMode, negate: bool) -> MapYaml {
        MapYaml {
            image: "m.pgm".into(),
            resolution_m: 0.1,
            origin: Pose2::default(),
            negate,
            occupied_thresh: 0.65,
            free_thresh: 0.25,
            mode,
        }
    }

    #[test]
    fn pixel_rules_follow_nav2() {
        let t = meta(MapMode::Trinary, false);
        // 0 black: occ 1 → occupied; 255 white: occ 0 → free; 128: occ 0.498 → unknown.
        assert_eq!(occupancy(&t, 0, 255), OCCUPIED);
        assert_eq!(occupancy(&t, 255, 255), FREE);
        assert_eq!(occupancy(&t, 128, 255), UNKNOWN);
        // The thresholds are strict: occ exactly 0.65 is not occupied. 0.35 · 100 = 35 of 100.
        assert_eq!(occupancy(&t, 35, 100), UNKNOWN);
        assert_eq!(occupancy(&t, 34, 100), OCCUPIED);
        assert_eq!(occupancy(&t, 75, 100), UNKNOWN);
        assert_eq!(occupancy(&t, 76, 100), FREE);
        let n = meta(MapMode::Trinary, true);
        assert_eq!(occupancy(&n, 0, 255), FREE);
        assert_eq!(occupancy(&n, 255, 255), OCCUPIED);
        let s = meta(MapMode::Scale, false);
        // occ = 0.5: (0.5 − 0.25) / 0.4 · 100 = 62.5 → ties to even: 62.
        assert_eq!(occupancy(&s, 50, 100), 62);
        // occ = 0.45: 50.
        assert_eq!(occupancy(&s, 55, 100), 50);
        let r = meta(MapMode::Raw, false);
        assert_eq!(occupancy(&r, 0, 255), 0);
        assert_eq!(occupancy(&r, 100, 255), 100);
        assert_eq!(occupancy(&r, 101, 255), UNKNOWN);
        assert_eq!(occupancy(&r, 37, 255), 37);
    }
}
