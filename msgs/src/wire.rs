//! How each message is decoded: small ones directly, large ones through a heap representation.

use serde::Deserialize;
use serde::de::DeserializeOwned;

use crate::*;

/// A message type's decoded form and how to turn it into the boxed message.
pub(crate) trait Wire: Sized {
    /// What serde decodes.
    type Repr: DeserializeOwned;
    /// The boxed message, or why the decoded data does not fit it.
    fn from_repr(r: Self::Repr) -> Result<Box<Self>, String>;
}

macro_rules! small {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            type Repr = $t;
            fn from_repr(r: $t) -> Result<Box<$t>, String> { Ok(Box::new(r)) }
        }
    )*};
}
small!(
    Odometry,
    Mission,
    DriveCmd,
    FsmState,
    Health,
    Forks,
    FleetOrders,
    FleetProgress,
    SafetyStatus,
    EmergencyStop,
    LocalizationStatus
);

/// A sequence of at most `N` items: refused as soon as it says it holds more (bincode says so
/// before the items: nothing is allocated for them), or once it has given more (JSON).
fn bounded<'de, D, T, const N: usize>(d: D) -> Result<Vec<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: Deserialize<'de>,
{
    struct V<T, const N: usize>(std::marker::PhantomData<T>);
    impl<'de, T: Deserialize<'de>, const N: usize> serde::de::Visitor<'de> for V<T, N> {
        type Value = Vec<T>;
        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(f, "a sequence of at most {N} items")
        }
        fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
            let too_many = |n: usize| {
                serde::de::Error::invalid_length(n, &format!("at most {N} items").as_str())
            };
            let hint = seq.size_hint().unwrap_or(0);
            if hint > N {
                return Err(too_many(hint));
            }
            let mut out = Vec::with_capacity(hint);
            while let Some(item) = seq.next_element()? {
                if out.len() == N {
                    return Err(too_many(N + 1));
                }
                out.push(item);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(V::<T, N>(std::marker::PhantomData))
}

fn fill<T: Copy + bytemuck::Zeroable, const N: usize>(
    dst: &mut FixedVec<T, N>,
    src: &[T],
    what: &str,
) -> Result<(), String> {
    dst.extend_from_slice(src)
        .map_err(|_| format!("{what}: {} items, at most {N} fit", src.len()))
}

#[derive(Deserialize)]
pub(crate) struct LaserScanRepr {
    header: Header,
    mount: Pose2,
    angle_min: f32,
    angle_increment: f32,
    range_min: f32,
    range_max: f32,
    #[serde(deserialize_with = "ranges")]
    ranges: Vec<f32>,
}

/// Scan ranges: `inf` marks a beam without a return. A text format (JSON, in recordings) has no
/// infinity and writes it as `null`, which reads back as `inf`; binary formats carry the number.
fn ranges<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f32>, D::Error> {
    if d.is_human_readable() {
        let v: Vec<Option<f32>> = bounded::<_, _, MAX_BEAMS>(d)?;
        Ok(v.into_iter().map(|r| r.unwrap_or(f32::INFINITY)).collect())
    } else {
        bounded::<_, _, MAX_BEAMS>(d)
    }
}

impl Wire for LaserScan {
    type Repr = LaserScanRepr;
    fn from_repr(r: LaserScanRepr) -> Result<Box<Self>, String> {
        let mut m = zeroed_box::<LaserScan>();
        m.header = r.header;
        m.mount = r.mount;
        m.angle_min = r.angle_min;
        m.angle_increment = r.angle_increment;
        m.range_min = r.range_min;
        m.range_max = r.range_max;
        fill(&mut m.ranges, &r.ranges, "scan ranges")?;
        Ok(m)
    }
}

#[derive(Deserialize)]
pub(crate) struct ObstaclePointsRepr {
    header: Header,
    sensor: Point2,
    #[serde(deserialize_with = "bounded::<_, _, MAX_POINTS>")]
    hits: Vec<Point2>,
    #[serde(deserialize_with = "bounded::<_, _, MAX_POINTS>")]
    free: Vec<Point2>,
}

impl Wire for ObstaclePoints {
    type Repr = ObstaclePointsRepr;
    fn from_repr(r: ObstaclePointsRepr) -> Result<Box<Self>, String> {
        let mut m = zeroed_box::<ObstaclePoints>();
        m.header = r.header;
        m.sensor = r.sensor;
        fill(&mut m.hits, &r.hits, "obstacle hits")?;
        fill(&mut m.free, &r.free, "free endpoints")?;
        Ok(m)
    }
}

#[derive(Deserialize)]
pub(crate) struct CostGridRepr {
    header: Header,
    origin: Point2,
    resolution_m: f64,
    width: u32,
    height: u32,
    inflation: crate::cost::Inflation,
    #[serde(deserialize_with = "bounded::<_, _, MAX_GRID_CELLS>")]
    cells: Vec<u8>,
}

impl Wire for CostGrid {
    type Repr = CostGridRepr;
    fn from_repr(r: CostGridRepr) -> Result<Box<Self>, String> {
        if r.width as usize * r.height as usize != r.cells.len() {
            return Err(format!(
                "grid of {} × {} with {} cells",
                r.width,
                r.height,
                r.cells.len()
            ));
        }
        let mut m = zeroed_box::<CostGrid>();
        m.header = r.header;
        m.origin = r.origin;
        m.resolution_m = r.resolution_m;
        m.width = r.width;
        m.height = r.height;
        m.inflation = r.inflation;
        fill(&mut m.cells, &r.cells, "grid cells")?;
        Ok(m)
    }
}

#[derive(Deserialize)]
pub(crate) struct PathRepr {
    header: Header,
    status: PlanStatus,
    expansions: u32,
    target: Point2,
    turn_first: bool,
    turn_yaw_rad: f64,
    #[serde(deserialize_with = "bounded::<_, _, MAX_PATH_POINTS>")]
    points: Vec<Point2>,
}

impl Wire for Path {
    type Repr = PathRepr;
    fn from_repr(r: PathRepr) -> Result<Box<Self>, String> {
        let mut m = zeroed_box::<Path>();
        m.header = r.header;
        m.status = r.status;
        m.expansions = r.expansions;
        m.target = r.target;
        m.turn_first = r.turn_first;
        m.turn_yaw_rad = r.turn_yaw_rad;
        fill(&mut m.points, &r.points, "path points")?;
        Ok(m)
    }
}
