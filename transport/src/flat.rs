//! The flat messages as blocks of bytes: which type a link carries, how a block read from shared
//! memory is checked before it is handed out as a reference, and the wire form of a borrowed
//! message.

use std::mem::{align_of, offset_of, size_of};

use msgs::{
    CostGrid, DriveCmd, EmergencyStop, FleetOrders, FleetProgress, Forks, FsmState, Health,
    LaserScan, LocalizationStatus, Mission, MsgKind, MsgRef, ObstaclePoints, Odometry, Path,
    SafetyStatus,
};
use serde::{Serialize, Serializer};

mod sealed {
    pub trait Sealed {}
}

/// A message type of `msgs` that a local link can carry in place: a flat, pointer-free
/// `#[repr(C)]` block, valid when zeroed.
///
/// Implemented for every type of [`msgs::MsgKind`]; sealed.
pub trait FlatMsg: Copy + bytemuck::Zeroable + sealed::Sealed + 'static {
    /// The kind of this type.
    const KIND: MsgKind;

    /// Borrows the message.
    fn msg_ref(&self) -> MsgRef<'_>;

    /// Checks the fields that not every bit pattern is valid for (enum discriminants, `bool`s), in
    /// a block of exactly `size_of::<Self>()` bytes.
    #[doc(hidden)]
    fn check_fields(bytes: &[u8]) -> Result<(), &'static str>;
}

/// Reads the `u32` at `offset` of `bytes` (the caller checked the length).
fn u32_at(bytes: &[u8], offset: usize) -> Option<u32> {
    let b = bytes.get(offset..offset + 4)?;
    Some(u32::from_ne_bytes([b[0], b[1], b[2], b[3]]))
}

/// `Ok` when the `u32` enum at `offset` is at most `max`.
fn enum_ok(bytes: &[u8], offset: usize, max: u32, what: &'static str) -> Result<(), &'static str> {
    match u32_at(bytes, offset) {
        Some(v) if v <= max => Ok(()),
        _ => Err(what),
    }
}

/// The largest discriminant of each `#[repr(u32)]` enum of `msgs`.
mod max {
    use msgs::{
        Direction, DriveStatus, Frame, LocalizationState, NavState, PlanStatus, SafetyAction,
        SafetyReason,
    };

    pub const FRAME: u32 = Frame::Laser as u32;
    pub const PLAN_STATUS: u32 = PlanStatus::StartBlocked as u32;
    pub const DIRECTION: u32 = Direction::Reverse as u32;
    pub const DRIVE_STATUS: u32 = DriveStatus::Stopped as u32;
    pub const NAV_STATE: u32 = NavState::Recover as u32;
    pub const SAFETY_ACTION: u32 = SafetyAction::Stopped as u32;
    pub const SAFETY_REASON: u32 = SafetyReason::EmergencyStop as u32;
    pub const LOCALIZATION_STATE: u32 = LocalizationState::Lost as u32;

    /// Stops the build when `msgs` adds a variant, so that the maxima above are looked at again
    /// (a missed one would drop valid messages as malformed).
    #[allow(dead_code)]
    fn exhaustive(
        f: Frame,
        p: PlanStatus,
        d: Direction,
        s: DriveStatus,
        n: NavState,
        (a, r): (SafetyAction, SafetyReason),
        l: LocalizationState,
    ) {
        match l {
            LocalizationState::Initializing
            | LocalizationState::Tracking
            | LocalizationState::Lost => {}
        }
        match a {
            SafetyAction::Pass | SafetyAction::Capped | SafetyAction::Stopped => {}
        }
        match r {
            SafetyReason::None
            | SafetyReason::ProtectiveField
            | SafetyReason::WarningField
            | SafetyReason::Limit
            | SafetyReason::Stale
            | SafetyReason::Latched
            | SafetyReason::Blind
            | SafetyReason::EmergencyStop => {}
        }
        match f {
            Frame::Map | Frame::Odom | Frame::Base | Frame::Laser => {}
        }
        match p {
            PlanStatus::Idle
            | PlanStatus::Found
            | PlanStatus::SubTarget
            | PlanStatus::NoPath
            | PlanStatus::StartBlocked => {}
        }
        match d {
            Direction::Forward | Direction::Reverse => {}
        }
        match s {
            DriveStatus::Idle
            | DriveStatus::Tracking
            | DriveStatus::Rotating
            | DriveStatus::SafetyStop
            | DriveStatus::Stopped => {}
        }
        match n {
            NavState::Idle
            | NavState::Rotate
            | NavState::Move
            | NavState::Avoid
            | NavState::Stop
            | NavState::Arrived
            | NavState::Forks
            | NavState::Recover => {}
        }
    }
}

macro_rules! flat {
    ($( $ty:ty => $variant:ident, |$b:ident| $check:block )*) => {
        $(
            impl sealed::Sealed for $ty {}
            impl FlatMsg for $ty {
                const KIND: MsgKind = MsgKind::$variant;
                fn msg_ref(&self) -> MsgRef<'_> {
                    MsgRef::$variant(self)
                }
                fn check_fields($b: &[u8]) -> Result<(), &'static str> {
                    enum_ok($b, offset_of!($ty, header.frame), max::FRAME, "bad header frame")?;
                    $check
                    Ok(())
                }
            }
        )*

        /// A checked view of `bytes` as a message of `kind`, in place.
        pub(crate) fn view(kind: MsgKind, bytes: &[u8]) -> Result<MsgRef<'_>, &'static str> {
            match kind {
                $( MsgKind::$variant => view_as::<$ty>(bytes).map(MsgRef::$variant), )*
            }
        }

        /// `bytes` as a message of `kind`, without the checks of [`view`].
        ///
        /// # Safety
        ///
        /// `bytes` passed [`view`] for `kind` and has not changed since.
        pub(crate) unsafe fn view_unchecked(kind: MsgKind, bytes: &[u8]) -> MsgRef<'_> {
            match kind {
                // SAFETY: the caller's contract: `view` accepted these bytes as this type.
                $( MsgKind::$variant => MsgRef::$variant(unsafe { &*(bytes.as_ptr() as *const $ty) }), )*
            }
        }

        /// The alignment the flat type of `kind` needs.
        #[cfg_attr(not(test), allow(dead_code))]
        pub(crate) fn align_of_kind(kind: MsgKind) -> usize {
            match kind {
                $( MsgKind::$variant => align_of::<$ty>(), )*
            }
        }
    };
}

flat! {
    Odometry => Odometry, |_b| {}
    LaserScan => Scan, |_b| {}
    ObstaclePoints => Points, |_b| {}
    CostGrid => Grid, |_b| {}
    Path => Path, |b| {
        enum_ok(b, offset_of!(Path, status), max::PLAN_STATUS, "bad plan status")?;
    }
    Mission => Mission, |b| {
        enum_ok(b, offset_of!(Mission, direction), max::DIRECTION, "bad direction")?;
        if !matches!(b.get(offset_of!(Mission, loaded)), Some(0 | 1)) {
            return Err("bad `loaded` flag");
        }
    }
    DriveCmd => DriveCmd, |b| {
        enum_ok(b, offset_of!(DriveCmd, status), max::DRIVE_STATUS, "bad drive status")?;
    }
    FsmState => FsmState, |b| {
        enum_ok(b, offset_of!(FsmState, state), max::NAV_STATE, "bad state")?;
        enum_ok(b, offset_of!(FsmState, previous), max::NAV_STATE, "bad previous state")?;
    }
    Health => Health, |_b| {}
    Forks => Forks, |b| {
        for (off, what) in [
            (offset_of!(Forks, lifted), "bad `lifted` flag"),
            (offset_of!(Forks, loaded), "bad `loaded` flag"),
        ] {
            enum_ok(b, off, 1, what)?;
        }
    }
    FleetOrders => FleetOrders, |_b| {}
    FleetProgress => FleetProgress, |b| {
        enum_ok(b, offset_of!(FleetProgress, done), 1, "bad `done` flag")?;
    }
    SafetyStatus => Safety, |b| {
        enum_ok(b, offset_of!(SafetyStatus, action), max::SAFETY_ACTION, "bad safety action")?;
        enum_ok(b, offset_of!(SafetyStatus, reason), max::SAFETY_REASON, "bad safety reason")?;
    }
    EmergencyStop => EmergencyStop, |b| {
        enum_ok(b, offset_of!(EmergencyStop, engaged), 1, "bad `engaged` flag")?;
        enum_ok(b, offset_of!(EmergencyStop, reset), 1, "bad `reset` flag")?;
    }
    LocalizationStatus => Localization, |b| {
        enum_ok(b, offset_of!(LocalizationStatus, state), max::LOCALIZATION_STATE, "bad localization state")?;
    }
}

/// `bytes` as a `&T`, after checking size, alignment and the fields with invalid bit patterns.
pub(crate) fn view_as<T: FlatMsg>(bytes: &[u8]) -> Result<&T, &'static str> {
    if bytes.len() != size_of::<T>() {
        return Err("wrong size for the link's message type");
    }
    if !(bytes.as_ptr() as usize).is_multiple_of(align_of::<T>()) {
        return Err("misaligned payload");
    }
    T::check_fields(bytes)?;
    // SAFETY: `bytes` is exactly one `T`, suitably aligned, initialized (shared memory, see
    // `local`), and every field whose type has invalid bit patterns was checked above: the other
    // fields are integers, floats and arrays of them (plus `FixedVec`/`Text` lengths, which their
    // readers clamp), valid for any bits. The reference borrows `bytes`, so it cannot outlive it.
    Ok(unsafe { &*(bytes.as_ptr() as *const T) })
}

/// The tag a local link writes in each sample's header for `kind`.
pub(crate) fn kind_tag(kind: MsgKind) -> u32 {
    MsgKind::ALL.iter().position(|k| *k == kind).unwrap_or(0) as u32
}

/// The tag of a raw byte link.
pub(crate) const BYTES_TAG: u32 = u32::MAX;

/// A borrowed message, serialized exactly as the owned [`msgs::Msg`] is (same variant index and
/// name), so a remote publisher encodes straight from the borrow and the subscriber decodes a
/// `Msg`.
pub(crate) struct WireMsg<'a>(pub MsgRef<'a>);

impl Serialize for WireMsg<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        // The indices and names of `msgs::Msg`'s variants, in declaration order (checked by the
        // test `wire_form_matches_owned_msg`).
        match self.0 {
            MsgRef::Odometry(m) => s.serialize_newtype_variant("Msg", 0, "Odometry", m),
            MsgRef::Scan(m) => s.serialize_newtype_variant("Msg", 1, "Scan", m),
            MsgRef::Points(m) => s.serialize_newtype_variant("Msg", 2, "Points", m),
            MsgRef::Grid(m) => s.serialize_newtype_variant("Msg", 3, "Grid", m),
            MsgRef::Path(m) => s.serialize_newtype_variant("Msg", 4, "Path", m),
            MsgRef::Mission(m) => s.serialize_newtype_variant("Msg", 5, "Mission", m),
            MsgRef::DriveCmd(m) => s.serialize_newtype_variant("Msg", 6, "DriveCmd", m),
            MsgRef::FsmState(m) => s.serialize_newtype_variant("Msg", 7, "FsmState", m),
            MsgRef::Health(m) => s.serialize_newtype_variant("Msg", 8, "Health", m),
            MsgRef::Forks(m) => s.serialize_newtype_variant("Msg", 9, "Forks", m),
            MsgRef::FleetOrders(m) => s.serialize_newtype_variant("Msg", 10, "FleetOrders", m),
            MsgRef::FleetProgress(m) => s.serialize_newtype_variant("Msg", 11, "FleetProgress", m),
            MsgRef::Safety(m) => s.serialize_newtype_variant("Msg", 12, "Safety", m),
            MsgRef::EmergencyStop(m) => s.serialize_newtype_variant("Msg", 13, "EmergencyStop", m),
            MsgRef::Localization(m) => s.serialize_newtype_variant("Msg", 14, "Localization", m),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use msgs::{Frame, Msg, Point2, zeroed_box};

    /// One message of every kind, with a few fields set.
    pub(crate) fn one_of_each() -> Vec<Msg> {
        let mut scan = zeroed_box::<LaserScan>();
        scan.header.frame = Frame::Laser;
        scan.ranges.resize(1081, 3.5).unwrap();
        let mut grid = zeroed_box::<CostGrid>();
        grid.width = 200;
        grid.height = 200;
        grid.cells.resize(40_000, 7).unwrap();
        let mut path = zeroed_box::<Path>();
        path.status = msgs::PlanStatus::SubTarget;
        path.points.push(Point2::new(1.0, 2.0)).unwrap();
        let mut mission = zeroed_box::<Mission>();
        mission.loaded = true;
        mission.direction = msgs::Direction::Reverse;
        let mut fsm = zeroed_box::<FsmState>();
        fsm.state = msgs::NavState::Arrived;
        fsm.cause = msgs::Text::new("goal reached");
        let mut orders = zeroed_box::<msgs::FleetOrders>();
        orders.grant = 2;
        orders.limit_m = 17.5;
        orders.pick_at = 3;
        orders.drop_at = msgs::NO_TASK;
        orders.nodes.extend_from_slice(&[4, 5, 6]).unwrap();
        orders.edges.extend_from_slice(&[9, 10]).unwrap();
        vec![
            Msg::from(zeroed_box::<Odometry>()),
            Msg::from(scan),
            Msg::from(zeroed_box::<ObstaclePoints>()),
            Msg::from(grid),
            Msg::from(path),
            Msg::from(mission),
            Msg::from(zeroed_box::<DriveCmd>()),
            Msg::from(fsm),
            Msg::from(zeroed_box::<Health>()),
            Msg::from(msgs::Forks {
                lifted: 1,
                loaded: 1,
                ..Default::default()
            }),
            Msg::from(orders),
            Msg::from(msgs::FleetProgress {
                grant: 3,
                along_m: 12.5,
                done: 1,
                ..Default::default()
            }),
            Msg::from(msgs::SafetyStatus {
                action: msgs::SafetyAction::Stopped,
                reason: msgs::SafetyReason::Blind,
                v_in_mps: 1.0,
                field_m: 1.4,
                stops: 2,
                ..Default::default()
            }),
            Msg::from(msgs::EmergencyStop {
                engaged: 1,
                reset: 0,
                ..Default::default()
            }),
            Msg::from(msgs::LocalizationStatus {
                state: msgs::LocalizationState::Lost,
                beams: 180,
                quality: 0.4,
                poor_for_s: 1.5,
                ..Default::default()
            }),
        ]
    }

    #[test]
    fn wire_form_matches_owned_msg() {
        let all = one_of_each();
        assert_eq!(all.len(), MsgKind::ALL.len());
        for m in &all {
            let owned = msgs::codec::encode(m).unwrap();
            let borrowed = msgs::codec::encode(&WireMsg(m.as_ref())).unwrap();
            assert_eq!(owned, borrowed, "{}", m.kind());
            let back: Msg = msgs::codec::decode(&borrowed).unwrap();
            assert_eq!(&back, m);
        }
    }

    fn bytes_of(m: MsgRef<'_>) -> Vec<u8> {
        // An aligned copy of the block, as u64 words.
        let n = m.kind().size_of();
        let mut words = vec![0u64; n.div_ceil(8)];
        let src: *const u8 = match m {
            MsgRef::Odometry(x) => (x as *const Odometry).cast(),
            MsgRef::Scan(x) => (x as *const LaserScan).cast(),
            MsgRef::Points(x) => (x as *const ObstaclePoints).cast(),
            MsgRef::Grid(x) => (x as *const CostGrid).cast(),
            MsgRef::Path(x) => (x as *const Path).cast(),
            MsgRef::Mission(x) => (x as *const Mission).cast(),
            MsgRef::DriveCmd(x) => (x as *const DriveCmd).cast(),
            MsgRef::FsmState(x) => (x as *const FsmState).cast(),
            MsgRef::Health(x) => (x as *const Health).cast(),
            MsgRef::Forks(x) => (x as *const Forks).cast(),
            MsgRef::FleetOrders(x) => (x as *const msgs::FleetOrders).cast(),
            MsgRef::FleetProgress(x) => (x as *const msgs::FleetProgress).cast(),
            MsgRef::Safety(x) => (x as *const msgs::SafetyStatus).cast(),
            MsgRef::EmergencyStop(x) => (x as *const msgs::EmergencyStop).cast(),
            MsgRef::Localization(x) => (x as *const msgs::LocalizationStatus).cast(),
        };
        // SAFETY: reads `n` bytes of a live message (padding included, into u64 storage that is
        // only compared, never interpreted as a message with invalid fields).
        unsafe { std::ptr::copy_nonoverlapping(src, words.as_mut_ptr().cast::<u8>(), n) };
        let mut out = Vec::with_capacity(n);
        for w in &words {
            out.extend_from_slice(&w.to_ne_bytes());
        }
        out.truncate(n);
        out
    }

    /// Random words in a block of every kind's size, and valid blocks with random words written
    /// over: the check refuses or accepts, never panics, and what it accepts encodes.
    #[test]
    fn random_blocks_are_refused_or_viewed_never_a_panic() {
        // xorshift64*: a fixed seed, no dependency.
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            state ^= state >> 12;
            state ^= state << 25;
            state ^= state >> 27;
            state.wrapping_mul(0x2545_F491_4F6C_DD1D)
        };
        let (mut accepted, mut refused) = (0u32, 0u32);
        for m in one_of_each() {
            let kind = m.kind();
            let valid = bytes_of(m.as_ref());
            for round in 0..400 {
                let n = kind.size_of();
                let mut words = vec![0u64; n.div_ceil(8)];
                if round % 2 == 0 {
                    // all random
                    words.iter_mut().for_each(|w| *w = next());
                } else {
                    // the valid block with a few words overwritten
                    // SAFETY: `words` has room for `n` bytes.
                    unsafe {
                        std::ptr::copy_nonoverlapping(
                            valid.as_ptr(),
                            words.as_mut_ptr().cast::<u8>(),
                            n,
                        )
                    };
                    for _ in 0..1 + next() % 4 {
                        let i = (next() % words.len() as u64) as usize;
                        words[i] = next();
                    }
                }
                // SAFETY: the u64 storage holds at least `n` initialized bytes.
                let block = unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), n) };
                match view(kind, block) {
                    Ok(v) => {
                        accepted += 1;
                        assert_eq!(v.kind(), kind);
                        assert!(msgs::codec::encode(&WireMsg(v)).is_ok(), "{kind}");
                    }
                    Err(_) => refused += 1,
                }
            }
        }
        // Both ways were taken: the check is neither a pass-all nor a refuse-all here.
        assert!(
            accepted > 0 && refused > 0,
            "{accepted} accepted, {refused} refused"
        );
    }

    #[test]
    fn views_accept_valid_blocks_and_refuse_bad_fields() {
        for m in one_of_each() {
            let kind = m.kind();
            let bytes = bytes_of(m.as_ref());
            // Put the bytes at an 8-aligned address.
            let mut words = vec![0u64; bytes.len().div_ceil(8)];
            // SAFETY: `words` has room for `bytes.len()` bytes.
            unsafe {
                std::ptr::copy_nonoverlapping(
                    bytes.as_ptr(),
                    words.as_mut_ptr().cast::<u8>(),
                    bytes.len(),
                )
            };
            // SAFETY: the u64 storage holds at least `bytes.len()` initialized bytes.
            let aligned =
                unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), bytes.len()) };
            let v = view(kind, aligned).unwrap();
            assert_eq!(v, m.as_ref());
            assert_eq!(v.header().frame, m.header().frame);
            // Wrong size.
            assert!(view(kind, &aligned[..aligned.len() - 1]).is_err());
            // A bad frame discriminant.
            let off = match kind {
                MsgKind::Odometry => offset_of!(Odometry, header.frame),
                MsgKind::Scan => offset_of!(LaserScan, header.frame),
                MsgKind::Points => offset_of!(ObstaclePoints, header.frame),
                MsgKind::Grid => offset_of!(CostGrid, header.frame),
                MsgKind::Path => offset_of!(Path, header.frame),
                MsgKind::Mission => offset_of!(Mission, header.frame),
                MsgKind::DriveCmd => offset_of!(DriveCmd, header.frame),
                MsgKind::FsmState => offset_of!(FsmState, header.frame),
                MsgKind::Health => offset_of!(Health, header.frame),
                MsgKind::Forks => offset_of!(Forks, header.frame),
                MsgKind::FleetOrders => offset_of!(msgs::FleetOrders, header.frame),
                MsgKind::FleetProgress => offset_of!(msgs::FleetProgress, header.frame),
                MsgKind::Safety => offset_of!(msgs::SafetyStatus, header.frame),
                MsgKind::EmergencyStop => offset_of!(msgs::EmergencyStop, header.frame),
                MsgKind::Localization => offset_of!(msgs::LocalizationStatus, header.frame),
            };
            // SAFETY: `off + 4 <= bytes.len()`; writes a u32 into the u64 storage.
            unsafe {
                std::ptr::write_unaligned(
                    words.as_mut_ptr().cast::<u8>().add(off).cast::<u32>(),
                    99,
                )
            };
            // SAFETY: as above.
            let corrupt =
                unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), bytes.len()) };
            assert!(view(kind, corrupt).is_err(), "{kind}: bad frame accepted");
        }
    }

    #[test]
    fn kinds_have_tags_and_small_alignment() {
        for k in MsgKind::ALL {
            assert!(align_of_kind(*k) <= 8, "{k}");
            assert_eq!(MsgKind::ALL[kind_tag(*k) as usize], *k);
        }
    }
}
