//! The forklift's frames: what the bridge and the drive controller say to each other, encoded and
//! decoded through the layout of a DBC ([`crate::dbc`]), each frame protected end to end by a
//! rolling counter and a CRC-8.
//!
//! [`ForkliftCan::new`] looks every message and signal it needs up by name, once, and reports
//! everything missing at once. After that, [`ForkliftCan::encode`] builds a sealed frame from a
//! typed [`Payload`] and [`ForkliftCan::decode`] checks a received frame's length and checksum
//! before it reads a single signal. The counter is checked by the receiver, which holds one
//! [`CounterCheck`] per message it listens to.
//!
//! The protection, as documented in the DBC's comments: `Counter` is 4 bits, incremented by 1
//! (mod 16) with each frame of a message the sender sends; `Checksum` is CRC-8/SAE-J1850
//! ([`crc8`]) over the data id (the CAN id as two bytes, low byte first) and every data byte
//! except the checksum's own, in order.

use config::{Diagnostic, Diagnostics};

use crate::bus::{CanFrame, CanId};
use crate::dbc::{Database, MessageLayout, SignalLayout};

/// The CRC-8/SAE-J1850 algorithm (poly 0x1D, init 0xFF, xorout 0xFF, not reflected).
const CRC8: crc::Crc<u8> = crc::Crc::<u8>::new(&crc::CRC_8_SAE_J1850);

/// CRC-8/SAE-J1850 of `id`'s low two bytes (low first) followed by `bytes`.
pub fn crc8(id: CanId, bytes: impl IntoIterator<Item = u8>) -> u8 {
    let raw = id.raw();
    let mut d = CRC8.digest();
    d.update(&[(raw & 0xFF) as u8, ((raw >> 8) & 0xFF) as u8]);
    for b in bytes {
        d.update(&[b]);
    }
    d.finalize()
}

/// Largest counter step a receiver accepts: 1 is the next frame, 2 and 3 mean one or two frames
/// were lost on the way.
pub const MAX_COUNTER_STEP: u8 = 3;

/// Why a received frame was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// No message of the DBC has this id.
    #[error("no message has id {0:#x}")]
    UnknownId(u32),
    /// The data length is not the message's size.
    #[error("{message}: {got} bytes, the DBC says {expected}")]
    WrongLength {
        /// The message.
        message: &'static str,
        /// Its size.
        expected: usize,
        /// What arrived.
        got: usize,
    },
    /// The checksum does not match the data.
    #[error("{message}: checksum {got:#04x}, the data gives {expected:#04x}")]
    BadChecksum {
        /// The message.
        message: &'static str,
        /// What the data gives.
        expected: u8,
        /// What the frame says.
        got: u8,
    },
    /// The counter repeated, went back, or jumped too far.
    #[error(
        "{message}: counter {got} after {last} (a step of 1 to {MAX_COUNTER_STEP} is accepted)"
    )]
    StaleCounter {
        /// The message.
        message: &'static str,
        /// The last accepted counter.
        last: u8,
        /// What arrived.
        got: u8,
    },
}

/// Tracks one message's rolling counter on the receiving side.
///
/// The first frame after [`CounterCheck::new`] or [`CounterCheck::reset`] sets the reference; each
/// later one must advance it by 1 to [`MAX_COUNTER_STEP`] (mod 16). A rejected frame leaves the
/// reference where it was, so a replayed or repeated frame never moves it; a sender that restarted
/// is accepted again when its counter comes round, or after the receiver's timeout resets it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CounterCheck {
    last: Option<u8>,
}

impl CounterCheck {
    /// A check that accepts any first counter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Accepts any next counter (after a receive timeout).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The last accepted counter.
    pub fn last(&self) -> Option<u8> {
        self.last
    }

    /// Checks `counter` (4 bits) and, when accepted, makes it the reference.
    pub fn accept(&mut self, message: &'static str, counter: u8) -> Result<(), FrameError> {
        let counter = counter & 0x0F;
        if let Some(last) = self.last {
            let step = counter.wrapping_sub(last) & 0x0F;
            if step == 0 || step > MAX_COUNTER_STEP {
                return Err(FrameError::StaleCounter {
                    message,
                    last,
                    got: counter,
                });
            }
        }
        self.last = Some(counter);
        Ok(())
    }
}

/// The sender's side of a rolling counter: 0, 1, …, 15, 0, …
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CounterGen {
    next: u8,
}

impl CounterGen {
    /// The counter for the next frame.
    pub fn next_value(&mut self) -> u8 {
        let c = self.next;
        self.next = (self.next + 1) & 0x0F;
        c
    }
}

/// Wheel-speed setpoints for the drive (`DriveCommand`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveCommand {
    /// Left wheel angular speed, rad/s, positive forward.
    pub left_radps: f64,
    /// Right wheel angular speed, rad/s, positive forward.
    pub right_radps: f64,
    /// Follow the setpoints (else: stop and hold).
    pub enable: bool,
}

/// Which wheel a feedback frame is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wheel {
    /// The left wheel (`WheelFeedbackLeft`).
    Left,
    /// The right wheel (`WheelFeedbackRight`).
    Right,
}

/// One wheel's measurement (`WheelFeedbackLeft`, `WheelFeedbackRight`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelFeedback {
    /// Measured angular speed, rad/s.
    pub speed_radps: f64,
    /// The encoder's running count (wraps at 2³²).
    pub ticks: u32,
}

/// The drive controller's status (`DriveStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct DriveStatusFrame {
    /// The drive has a fault and stopped the wheels.
    pub drive_fault: bool,
    /// The emergency-stop circuit is open.
    pub estop: bool,
    /// The truck's reset button is pressed: after an emergency stop is released, the deliberate
    /// act that lets it drive again.
    pub reset_request: bool,
    /// The drive's own heartbeat timeout tripped.
    pub heartbeat_lost: bool,
    /// The drive is following setpoints.
    pub drive_enabled: bool,
    /// Which fault (0: none).
    pub fault_code: u8,
    /// Battery voltage, V.
    pub battery_v: f64,
    /// State of charge, %.
    pub soc_pct: f64,
    /// Motor temperature, °C.
    pub motor_temp_c: f64,
}

/// What the forks should do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum ForkAction {
    /// Stay where they are.
    #[default]
    Hold,
    /// Lift.
    Up,
    /// Lower.
    Down,
}

/// A fork command (`ForkCommand`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForkCommand {
    /// What to do.
    pub action: ForkAction,
    /// How fast, m/s.
    pub speed_mps: f64,
}

/// The fork carriage's status (`ForkStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ForkStatus {
    /// Height above the lowest position, m.
    pub height_m: f64,
    /// At the lowest position.
    pub at_bottom: bool,
    /// At the highest position.
    pub at_top: bool,
    /// Moving.
    pub moving: bool,
    /// The load sensor: a bin is on the forks.
    pub loaded: bool,
}

/// Any one of the forklift's frames, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Payload {
    /// `DriveCommand`.
    DriveCommand(DriveCommand),
    /// `WheelFeedbackLeft` or `WheelFeedbackRight`.
    Wheel(Wheel, WheelFeedback),
    /// `DriveStatus`.
    Status(DriveStatusFrame),
    /// `ForkCommand`.
    ForkCommand(ForkCommand),
    /// `ForkStatus`.
    ForkStatus(ForkStatus),
}

/// The messages of the protocol, as the receiver's counters are indexed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MessageKind {
    /// `DriveCommand`.
    DriveCommand = 0,
    /// `WheelFeedbackLeft`.
    WheelLeft = 1,
    /// `WheelFeedbackRight`.
    WheelRight = 2,
    /// `DriveStatus`.
    Status = 3,
    /// `ForkCommand`.
    ForkCommand = 4,
    /// `ForkStatus`.
    ForkStatus = 5,
}

impl MessageKind {
    /// Every message.
    pub const ALL: [MessageKind; 6] = [
        MessageKind::DriveCommand,
        MessageKind::WheelLeft,
        MessageKind::WheelRight,
        MessageKind::Status,
        MessageKind::ForkCommand,
        MessageKind::ForkStatus,
    ];

    /// The message's name in the DBC.
    pub fn dbc_name(self) -> &'static str {
        match self {
            MessageKind::DriveCommand => "DriveCommand",
            MessageKind::WheelLeft => "WheelFeedbackLeft",
            MessageKind::WheelRight => "WheelFeedbackRight",
            MessageKind::Status => "DriveStatus",
            MessageKind::ForkCommand => "ForkCommand",
            MessageKind::ForkStatus => "ForkStatus",
        }
    }
}

impl Payload {
    /// Which message this is.
    pub fn kind(&self) -> MessageKind {
        match self {
            Payload::DriveCommand(_) => MessageKind::DriveCommand,
            Payload::Wheel(Wheel::Left, _) => MessageKind::WheelLeft,
            Payload::Wheel(Wheel::Right, _) => MessageKind::WheelRight,
            Payload::Status(_) => MessageKind::Status,
            Payload::ForkCommand(_) => MessageKind::ForkCommand,
            Payload::ForkStatus(_) => MessageKind::ForkStatus,
        }
    }
}

/// A message with its end-to-end protection.
#[derive(Debug, Clone)]
struct Protected {
    kind: MessageKind,
    msg: MessageLayout,
    counter: SignalLayout,
    checksum: SignalLayout,
    checksum_byte: usize,
}

impl Protected {
    fn crc(&self, data: &[u8]) -> u8 {
        let skip = self.checksum_byte;
        crc8(
            self.msg.id,
            data.iter()
                .enumerate()
                .filter(move |(i, _)| *i != skip)
                .map(|(_, b)| *b),
        )
    }
}

#[derive(Debug, Clone)]
struct DriveCommandSignals {
    left: SignalLayout,
    right: SignalLayout,
    enable: SignalLayout,
}

#[derive(Debug, Clone)]
struct WheelSignals {
    speed: SignalLayout,
    ticks: SignalLayout,
}

#[derive(Debug, Clone)]
struct StatusSignals {
    fault: SignalLayout,
    estop: SignalLayout,
    reset: SignalLayout,
    heartbeat_lost: SignalLayout,
    enabled: SignalLayout,
    fault_code: SignalLayout,
    voltage: SignalLayout,
    soc: SignalLayout,
    temperature: SignalLayout,
}

#[derive(Debug, Clone)]
struct ForkCommandSignals {
    action: SignalLayout,
    speed: SignalLayout,
}

#[derive(Debug, Clone)]
struct ForkStatusSignals {
    height: SignalLayout,
    at_bottom: SignalLayout,
    at_top: SignalLayout,
    moving: SignalLayout,
    loaded: SignalLayout,
}

/// The forklift protocol, bound to the layout of one DBC.
#[derive(Debug, Clone)]
pub struct ForkliftCan {
    messages: [Protected; 6],
    drive_cmd: DriveCommandSignals,
    wheel: [WheelSignals; 2],
    status: StatusSignals,
    fork_cmd: ForkCommandSignals,
    fork_status: ForkStatusSignals,
}

/// Collects lookups, keeping every error.
struct Lookup<'a> {
    db: &'a Database,
    errors: Vec<Diagnostic>,
}

impl Lookup<'_> {
    fn message(&mut self, kind: MessageKind) -> Option<MessageLayout> {
        self.db
            .message(kind.dbc_name())
            .map_err(|e| self.errors.push(e))
            .ok()
    }

    fn signal(&mut self, m: &Option<MessageLayout>, name: &str) -> Option<SignalLayout> {
        let m = m.as_ref()?;
        self.db
            .signal(m, name)
            .map_err(|e| self.errors.push(e))
            .ok()
    }

    fn protected(&mut self, kind: MessageKind) -> (Option<MessageLayout>, Option<Protected>) {
        let m = self.message(kind);
        let counter = self.signal(&m, "Counter");
        let checksum = self.signal(&m, "Checksum");
        let (Some(msg), Some(counter), Some(checksum)) = (m.clone(), counter, checksum) else {
            return (m, None);
        };
        if counter.size != 4 {
            self.errors.push(self.db.signal_error(
                &msg,
                "Counter",
                format_args!("must be 4 bits long, not {}", counter.size),
            ));
            return (m, None);
        }
        let Some(checksum_byte) = checksum.whole_byte() else {
            self.errors.push(self.db.signal_error(
                &msg,
                "Checksum",
                "must fill exactly one byte (8 bits from a byte boundary)",
            ));
            return (m, None);
        };
        (
            m,
            Some(Protected {
                kind,
                msg,
                counter,
                checksum,
                checksum_byte,
            }),
        )
    }
}

impl ForkliftCan {
    /// Looks up every message and signal the protocol needs in `db`; every one missing or badly
    /// laid out is reported, each at its place in the file.
    pub fn new(db: &Database) -> Result<ForkliftCan, Diagnostics> {
        let mut l = Lookup {
            db,
            errors: Vec::new(),
        };
        let (cm, cp) = l.protected(MessageKind::DriveCommand);
        let drive_cmd = (
            l.signal(&cm, "LeftWheelSpeedCmd"),
            l.signal(&cm, "RightWheelSpeedCmd"),
            l.signal(&cm, "DriveEnable"),
        );
        let mut wheel_parts = Vec::new();
        for kind in [MessageKind::WheelLeft, MessageKind::WheelRight] {
            let (m, p) = l.protected(kind);
            let s = (l.signal(&m, "WheelSpeed"), l.signal(&m, "EncoderTicks"));
            wheel_parts.push((p, s));
        }
        let (sm, sp) = l.protected(MessageKind::Status);
        let status = [
            "DriveFault",
            "EStop",
            "ResetRequest",
            "HeartbeatLost",
            "DriveEnabled",
            "FaultCode",
            "BatteryVoltage",
            "StateOfCharge",
            "MotorTemperature",
        ]
        .map(|n| l.signal(&sm, n));
        let (fm, fp) = l.protected(MessageKind::ForkCommand);
        let fork_cmd = (l.signal(&fm, "ForkAction"), l.signal(&fm, "ForkSpeed"));
        let (fsm, fsp) = l.protected(MessageKind::ForkStatus);
        let fork_status =
            ["ForkHeight", "AtBottom", "AtTop", "Moving", "Loaded"].map(|n| l.signal(&fsm, n));
        if !l.errors.is_empty() {
            return Err(Diagnostics(l.errors));
        }
        let mut wheels = wheel_parts.into_iter();
        let (Some((Some(lp), (Some(ls), Some(lt)))), Some((Some(rp), (Some(rs), Some(rt))))) =
            (wheels.next(), wheels.next())
        else {
            return Err(db.source_error("wheel feedback messages incomplete").into());
        };
        let (
            Some(cp),
            Some(sp),
            Some(fp),
            Some(fsp),
            (Some(left), Some(right), Some(enable)),
            (Some(action), Some(fspeed)),
        ) = (cp, sp, fp, fsp, drive_cmd, fork_cmd)
        else {
            return Err(db.source_error("messages incomplete").into());
        };
        let [
            Some(fault),
            Some(estop),
            Some(reset),
            Some(heartbeat_lost),
            Some(enabled),
            Some(fault_code),
            Some(voltage),
            Some(soc),
            Some(temperature),
        ] = status
        else {
            return Err(db.source_error("DriveStatus incomplete").into());
        };
        let [
            Some(height),
            Some(at_bottom),
            Some(at_top),
            Some(moving),
            Some(loaded),
        ] = fork_status
        else {
            return Err(db.source_error("ForkStatus incomplete").into());
        };
        let messages = [cp, lp, rp, sp, fp, fsp];
        // Two messages on one id would make a frame ambiguous.
        for (i, a) in messages.iter().enumerate() {
            if let Some(b) = messages[..i].iter().find(|b| b.msg.id == a.msg.id) {
                return Err(db
                    .message_error(
                        &a.msg,
                        format!("message `{}` has the id of `{}`", a.msg.name, b.msg.name),
                    )
                    .into());
            }
        }
        Ok(ForkliftCan {
            messages,
            drive_cmd: DriveCommandSignals {
                left,
                right,
                enable,
            },
            wheel: [
                WheelSignals {
                    speed: ls,
                    ticks: lt,
                },
                WheelSignals {
                    speed: rs,
                    ticks: rt,
                },
            ],
            status: StatusSignals {
                fault,
                estop,
                reset,
                heartbeat_lost,
                enabled,
                fault_code,
                voltage,
                soc,
                temperature,
            },
            fork_cmd: ForkCommandSignals {
                action,
                speed: fspeed,
            },
            fork_status: ForkStatusSignals {
                height,
                at_bottom,
                at_top,
                moving,
                loaded,
            },
        })
    }

    /// The protocol of the shipped DBC.
    pub fn shipped() -> Result<ForkliftCan, Diagnostics> {
        ForkliftCan::new(&Database::shipped()?)
    }

    /// The largest wheel speed a drive command can carry in either direction, rad/s (the DBC's
    /// range of the two wheel setpoints; infinite without one).
    pub fn max_wheel_command_radps(&self) -> f64 {
        let reach = |s: &SignalLayout| {
            if s.min < s.max {
                s.min.abs().min(s.max.abs())
            } else {
                f64::INFINITY
            }
        };
        reach(&self.drive_cmd.left).min(reach(&self.drive_cmd.right))
    }

    /// The layout of one message.
    pub fn message(&self, kind: MessageKind) -> &MessageLayout {
        &self.messages[kind as usize].msg
    }

    /// The message with id `id`.
    pub fn kind_of(&self, id: CanId) -> Option<MessageKind> {
        self.messages
            .iter()
            .find(|p| p.msg.id == id)
            .map(|p| p.kind)
    }

    /// A sealed frame of `payload` with rolling counter `counter` (its low 4 bits).
    pub fn encode(&self, payload: &Payload, counter: u8) -> CanFrame {
        let p = &self.messages[payload.kind() as usize];
        let mut data = [0u8; 8];
        let d = &mut data[..p.msg.len];
        match payload {
            Payload::DriveCommand(c) => {
                let s = &self.drive_cmd;
                s.left.encode(d, c.left_radps);
                s.right.encode(d, c.right_radps);
                s.enable.encode_bool(d, c.enable);
            }
            Payload::Wheel(w, f) => {
                let s = &self.wheel[*w as usize];
                s.speed.encode(d, f.speed_radps);
                s.ticks.write_raw(d, i128::from(f.ticks));
            }
            Payload::Status(st) => {
                let s = &self.status;
                s.fault.encode_bool(d, st.drive_fault);
                s.estop.encode_bool(d, st.estop);
                s.reset.encode_bool(d, st.reset_request);
                s.heartbeat_lost.encode_bool(d, st.heartbeat_lost);
                s.enabled.encode_bool(d, st.drive_enabled);
                s.fault_code.write_raw(d, i128::from(st.fault_code));
                s.voltage.encode(d, st.battery_v);
                s.soc.encode(d, st.soc_pct);
                s.temperature.encode(d, st.motor_temp_c);
            }
            Payload::ForkCommand(c) => {
                let s = &self.fork_cmd;
                let raw = match c.action {
                    ForkAction::Hold => 0,
                    ForkAction::Up => 1,
                    ForkAction::Down => 2,
                };
                s.action.write_raw(d, raw);
                s.speed.encode(d, c.speed_mps);
            }
            Payload::ForkStatus(st) => {
                let s = &self.fork_status;
                s.height.encode(d, st.height_m);
                s.at_bottom.encode_bool(d, st.at_bottom);
                s.at_top.encode_bool(d, st.at_top);
                s.moving.encode_bool(d, st.moving);
                s.loaded.encode_bool(d, st.loaded);
            }
        }
        p.counter.write_raw(d, i128::from(counter & 0x0F));
        let crc = p.crc(d);
        p.checksum.write_raw(d, i128::from(crc));
        CanFrame::from_array(p.msg.id, data, p.msg.len)
    }

    /// Checks a received frame's length and checksum, then decodes it: the payload and its
    /// counter (which the receiver checks with its [`CounterCheck`]).
    pub fn decode(&self, frame: &CanFrame) -> Result<(Payload, u8), FrameError> {
        let Some(kind) = self.kind_of(frame.id()) else {
            return Err(FrameError::UnknownId(frame.id().raw()));
        };
        let p = &self.messages[kind as usize];
        let d = frame.data();
        if d.len() != p.msg.len {
            return Err(FrameError::WrongLength {
                message: kind.dbc_name(),
                expected: p.msg.len,
                got: d.len(),
            });
        }
        let got = d[p.checksum_byte];
        let expected = p.crc(d);
        if got != expected {
            return Err(FrameError::BadChecksum {
                message: kind.dbc_name(),
                expected,
                got,
            });
        }
        let counter = (p.counter.raw_bits(d) & 0x0F) as u8;
        let payload = match kind {
            MessageKind::DriveCommand => {
                let s = &self.drive_cmd;
                Payload::DriveCommand(DriveCommand {
                    left_radps: s.left.decode(d),
                    right_radps: s.right.decode(d),
                    enable: s.enable.decode_bool(d),
                })
            }
            MessageKind::WheelLeft | MessageKind::WheelRight => {
                let w = if kind == MessageKind::WheelLeft {
                    Wheel::Left
                } else {
                    Wheel::Right
                };
                let s = &self.wheel[w as usize];
                Payload::Wheel(
                    w,
                    WheelFeedback {
                        speed_radps: s.speed.decode(d),
                        ticks: s.ticks.raw_bits(d) as u32,
                    },
                )
            }
            MessageKind::Status => {
                let s = &self.status;
                Payload::Status(DriveStatusFrame {
                    drive_fault: s.fault.decode_bool(d),
                    estop: s.estop.decode_bool(d),
                    reset_request: s.reset.decode_bool(d),
                    heartbeat_lost: s.heartbeat_lost.decode_bool(d),
                    drive_enabled: s.enabled.decode_bool(d),
                    fault_code: s.fault_code.raw_bits(d) as u8,
                    battery_v: s.voltage.decode(d),
                    soc_pct: s.soc.decode(d),
                    motor_temp_c: s.temperature.decode(d),
                })
            }
            MessageKind::ForkCommand => {
                let s = &self.fork_cmd;
                let action = match s.action.raw_bits(d) {
                    1 => ForkAction::Up,
                    2 => ForkAction::Down,
                    // 3 is undefined: the safe reading is to hold.
                    _ => ForkAction::Hold,
                };
                Payload::ForkCommand(ForkCommand {
                    action,
                    speed_mps: s.speed.decode(d),
                })
            }
            MessageKind::ForkStatus => {
                let s = &self.fork_status;
                Payload::ForkStatus(ForkStatus {
                    height_m: s.height.decode(d),
                    at_bottom: s.at_bottom.decode_bool(d),
                    at_top: s.at_top.decode_bool(d),
                    moving: s.moving.decode_bool(d),
                    loaded: s.loaded.decode_bool(d),
                })
            }
        };
        Ok((payload, counter))
    }
}

/// A receiver's counter checks, one per message.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counters {
    checks: [CounterCheck; 6],
}

impl Counters {
    /// Checks the counter of a frame of `kind`.
    pub fn accept(&mut self, kind: MessageKind, counter: u8) -> Result<(), FrameError> {
        self.checks[kind as usize].accept(kind.dbc_name(), counter)
    }

    /// Resets the check of `kind` (after a receive timeout).
    pub fn reset(&mut self, kind: MessageKind) {
        self.checks[kind as usize].reset();
    }

    /// The last accepted counter of `kind`.
    pub fn last(&self, kind: MessageKind) -> Option<u8> {
        self.checks[kind as usize].last()
    }
}
