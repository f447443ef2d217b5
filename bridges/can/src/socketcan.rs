//! SocketCAN (Linux) behind the `socketcan` cargo feature: [`open`] gives a non-blocking
//! [`CanBus`](crate::bus::CanBus) on a named interface (`can0`, `vcan0`), with error frames
//! delivered as [`BusEvent::ErrorFrame`](crate::bus::BusEvent::ErrorFrame) and bus-off as
//! [`BusEvent::BusOff`](crate::bus::BusEvent::BusOff).
//!
//! Without the feature (the default build needs nothing from the system) [`open`] says how to get
//! it.

#[cfg(not(all(feature = "socketcan", target_os = "linux")))]
use crate::bus::CanBus;

/// Opens SocketCAN interface `interface`, non-blocking, with every error class reported.
#[cfg(all(feature = "socketcan", target_os = "linux"))]
pub fn open(interface: &str) -> Result<Box<dyn crate::bus::CanBus>, String> {
    Ok(Box::new(imp::SocketCanBus::open(interface)?))
}

/// Without the `socketcan` feature there is no SocketCAN: the error says how to build it.
#[cfg(not(all(feature = "socketcan", target_os = "linux")))]
pub fn open(interface: &str) -> Result<Box<dyn CanBus>, String> {
    Err(format!(
        "`bus: socketcan` (interface `{interface}`) needs SocketCAN: build on Linux with `--features can-bridge/socketcan`"
    ))
}

#[cfg(all(feature = "socketcan", target_os = "linux"))]
pub use imp::SocketCanBus;

#[cfg(all(feature = "socketcan", target_os = "linux"))]
mod imp {
    use socketcan::{
        CanFrame as SockFrame, EmbeddedFrame, ErrorCause, ExtendedId, Id, Socket, SocketOptions,
        StandardId,
    };

    use crate::bus::{BusError, BusEvent, CanBus, CanFrame, CanId};

    /// A SocketCAN socket as a [`CanBus`].
    pub struct SocketCanBus {
        sock: socketcan::CanSocket,
        interface: String,
    }

    impl std::fmt::Debug for SocketCanBus {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.debug_struct("SocketCanBus")
                .field("interface", &self.interface)
                .finish()
        }
    }

    impl SocketCanBus {
        /// Opens `interface`, non-blocking, receiving error frames.
        pub fn open(interface: &str) -> Result<SocketCanBus, String> {
            let sock = socketcan::CanSocket::open(interface)
                .map_err(|e| format!("cannot open SocketCAN interface `{interface}`: {e}"))?;
            sock.set_nonblocking(true).map_err(|e| {
                format!("SocketCAN `{interface}`: cannot make it non-blocking: {e}")
            })?;
            sock.set_error_filter_accept_all().map_err(|e| {
                format!("SocketCAN `{interface}`: cannot ask for error frames: {e}")
            })?;
            Ok(SocketCanBus {
                sock,
                interface: interface.to_string(),
            })
        }
    }

    /// Linux `ENETDOWN`: the controller is off the bus.
    const ENETDOWN: i32 = 100;
    /// Linux `ENOBUFS`: the transmit queue is full.
    const ENOBUFS: i32 = 105;

    fn io(e: std::io::Error) -> BusError {
        match e.raw_os_error() {
            Some(ENOBUFS) => BusError::TxFull,
            Some(ENETDOWN) => BusError::BusOff,
            _ => BusError::Io(e.to_string()),
        }
    }

    impl CanBus for SocketCanBus {
        fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
            let id: Id = match frame.id() {
                CanId::Standard(i) => StandardId::new(i)
                    .map(Id::Standard)
                    .ok_or_else(|| BusError::Io(format!("id {i:#x} is not 11-bit")))?,
                CanId::Extended(i) => ExtendedId::new(i)
                    .map(Id::Extended)
                    .ok_or_else(|| BusError::Io(format!("id {i:#x} is not 29-bit")))?,
            };
            let f = SockFrame::new(id, frame.data())
                .ok_or_else(|| BusError::Io("frame longer than 8 bytes".into()))?;
            self.sock.write_frame(&f).map_err(io)
        }

        fn recv(&mut self) -> Result<Option<BusEvent>, BusError> {
            loop {
                match self.sock.read_frame() {
                    Ok(SockFrame::Data(f)) => {
                        let id = match f.id() {
                            Id::Standard(s) => CanId::Standard(s.as_raw()),
                            Id::Extended(e) => CanId::Extended(e.as_raw()),
                        };
                        if let Some(frame) = CanFrame::new(id, f.data()) {
                            return Ok(Some(BusEvent::Frame(frame)));
                        }
                    }
                    // Remote frames carry nothing the bridge uses.
                    Ok(SockFrame::Remote(_)) => continue,
                    Ok(SockFrame::Error(e)) => {
                        let err = e.into_error();
                        let causes: Vec<&ErrorCause> = err.causes().collect();
                        let ev = if causes.iter().any(|c| matches!(c, ErrorCause::BusOff)) {
                            BusEvent::BusOff
                        } else if causes.iter().any(|c| matches!(c, ErrorCause::Restarted)) {
                            BusEvent::Restarted
                        } else {
                            BusEvent::ErrorFrame
                        };
                        return Ok(Some(ev));
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                    Err(e) => return Err(io(e)),
                }
            }
        }
    }
}
