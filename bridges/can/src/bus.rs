//! CAN transports: the [`CanBus`] trait, frames, and the in-process [`VirtualBus`].
//!
//! A bus is polled: [`CanBus::send`] queues one frame, [`CanBus::recv`] returns the next event
//! (a frame, or a fault the controller reported) or `None` at once when nothing is pending. No
//! call blocks, so a bridge reads everything that arrived once per control cycle.
//!
//! The [`VirtualBus`] connects any number of endpoints in one process: every frame an endpoint
//! sends is delivered to every other endpoint, in order. Tests inject faults through it: bus-off,
//! error frames, corrupted bytes, and frames from a node that is not there.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, MutexGuard};

/// A CAN identifier.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CanId {
    /// 11-bit.
    Standard(u16),
    /// 29-bit.
    Extended(u32),
}

impl CanId {
    /// The identifier's number (without any flag).
    pub fn raw(self) -> u32 {
        match self {
            CanId::Standard(id) => u32::from(id),
            CanId::Extended(id) => id,
        }
    }
}

/// A classic CAN data frame: an id and 0 to 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanFrame {
    id: CanId,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A frame with `data` (`None` if longer than 8 bytes).
    pub fn new(id: CanId, data: &[u8]) -> Option<CanFrame> {
        if data.len() > 8 {
            return None;
        }
        let mut d = [0u8; 8];
        d[..data.len()].copy_from_slice(data);
        Some(CanFrame {
            id,
            len: data.len() as u8,
            data: d,
        })
    }

    /// A frame of the first `len` bytes of `data` (`len` is capped at 8).
    pub fn from_array(id: CanId, data: [u8; 8], len: usize) -> CanFrame {
        CanFrame {
            id,
            len: len.min(8) as u8,
            data,
        }
    }

    /// The identifier.
    pub fn id(&self) -> CanId {
        self.id
    }

    /// The data bytes.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The data bytes, to change in place.
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data[..self.len as usize]
    }

    /// The data length.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether the frame carries no data.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// What a receive returns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    /// A data frame from another node.
    Frame(CanFrame),
    /// The controller saw an error frame on the bus (a protocol, CRC or stuffing error, a
    /// missing acknowledge…): something on the bus is wrong.
    ErrorFrame,
    /// The controller went bus-off: it takes no part in traffic until it recovers.
    BusOff,
    /// The controller recovered from bus-off.
    Restarted,
}

/// A transport failure.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BusError {
    /// The controller is bus-off: nothing can be sent.
    #[error("the CAN controller is bus-off")]
    BusOff,
    /// The transmit queue is full.
    #[error("the CAN transmit queue is full")]
    TxFull,
    /// The operating system refused (SocketCAN).
    #[error("CAN I/O error: {0}")]
    Io(String),
}

/// A CAN transport: non-blocking send and receive.
pub trait CanBus: Send {
    /// Queues `frame` for transmission.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError>;

    /// The next event, or `None` at once when nothing is pending.
    fn recv(&mut self) -> Result<Option<BusEvent>, BusError>;
}

impl<B: CanBus + ?Sized> CanBus for Box<B> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        (**self).send(frame)
    }
    fn recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        (**self).recv()
    }
}

/// Events a virtual endpoint holds before the oldest are dropped (as a socket's receive buffer).
pub const VIRTUAL_QUEUE_CAPACITY: usize = 4096;

#[derive(Debug, Default)]
struct Corruption {
    byte: usize,
    xor: u8,
}

#[derive(Debug, Default)]
struct BusState {
    /// One receive queue per endpoint; `None` once the endpoint was dropped.
    queues: Vec<Option<VecDeque<BusEvent>>>,
    bus_off: bool,
    corrupt: VecDeque<Corruption>,
    frames: u64,
    overflows: u64,
}

impl BusState {
    fn deliver(&mut self, from: Option<usize>, ev: BusEvent) {
        for (i, q) in self.queues.iter_mut().enumerate() {
            if Some(i) == from {
                continue;
            }
            if let Some(q) = q {
                if q.len() >= VIRTUAL_QUEUE_CAPACITY {
                    q.pop_front();
                    self.overflows += 1;
                }
                q.push_back(ev);
            }
        }
    }

    fn transmit(&mut self, from: Option<usize>, frame: &CanFrame) -> Result<(), BusError> {
        if self.bus_off {
            return Err(BusError::BusOff);
        }
        let mut f = *frame;
        if let Some(c) = self.corrupt.pop_front()
            && let Some(b) = f.data_mut().get_mut(c.byte)
        {
            *b ^= c.xor;
        }
        self.frames += 1;
        self.deliver(from, BusEvent::Frame(f));
        Ok(())
    }
}

/// An in-process CAN bus. Clone it to share; [`VirtualBus::endpoint`] attaches a node.
#[derive(Debug, Clone, Default)]
pub struct VirtualBus {
    state: Arc<Mutex<BusState>>,
}

impl VirtualBus {
    /// A bus with no endpoint yet.
    pub fn new() -> VirtualBus {
        VirtualBus::default()
    }

    fn lock(&self) -> MutexGuard<'_, BusState> {
        // A panic elsewhere while holding the lock leaves plain queues behind: still usable.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Attaches a new node; it receives every frame sent from now on by any other node.
    pub fn endpoint(&self) -> VirtualEndpoint {
        let mut s = self.lock();
        s.queues.push(Some(VecDeque::new()));
        VirtualEndpoint {
            bus: self.clone(),
            index: s.queues.len() - 1,
        }
    }

    /// Puts `frame` on the bus as a node that is not attached would (a test's forged frame):
    /// every endpoint receives it. Fails when the bus is off.
    pub fn inject(&self, frame: &CanFrame) -> Result<(), BusError> {
        self.lock().transmit(None, frame)
    }

    /// Every controller sees an error frame.
    pub fn error_frame(&self) {
        self.lock().deliver(None, BusEvent::ErrorFrame);
    }

    /// Takes the bus off (every controller reports bus-off, every send fails) or back on (every
    /// controller reports it restarted).
    pub fn set_bus_off(&self, off: bool) {
        let mut s = self.lock();
        if s.bus_off != off {
            s.bus_off = off;
            let ev = if off {
                BusEvent::BusOff
            } else {
                BusEvent::Restarted
            };
            s.deliver(None, ev);
        }
    }

    /// Whether the bus is off.
    pub fn is_bus_off(&self) -> bool {
        self.lock().bus_off
    }

    /// The next `count` frames sent by anyone reach the others with data byte `byte` XORed with
    /// `xor` (a corruption the CAN CRC missed: what the frames' own checksums are for).
    pub fn corrupt_next(&self, count: usize, byte: usize, xor: u8) {
        let mut s = self.lock();
        for _ in 0..count {
            s.corrupt.push_back(Corruption { byte, xor });
        }
    }

    /// Frames carried so far.
    pub fn frames(&self) -> u64 {
        self.lock().frames
    }

    /// Events dropped because an endpoint's queue was full.
    pub fn overflows(&self) -> u64 {
        self.lock().overflows
    }
}

/// One node on a [`VirtualBus`]. Dropping it detaches the node.
#[derive(Debug)]
pub struct VirtualEndpoint {
    bus: VirtualBus,
    index: usize,
}

impl VirtualEndpoint {
    /// The bus this endpoint is on.
    pub fn bus(&self) -> &VirtualBus {
        &self.bus
    }
}

impl CanBus for VirtualEndpoint {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        self.bus.lock().transmit(Some(self.index), frame)
    }

    fn recv(&mut self) -> Result<Option<BusEvent>, BusError> {
        let mut s = self.bus.lock();
        Ok(s.queues
            .get_mut(self.index)
            .and_then(|q| q.as_mut())
            .and_then(|q| q.pop_front()))
    }
}

impl Drop for VirtualEndpoint {
    fn drop(&mut self) {
        let mut s = self.bus.lock();
        if let Some(q) = s.queues.get_mut(self.index) {
            *q = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u16, data: &[u8]) -> CanFrame {
        CanFrame::new(CanId::Standard(id), data).unwrap()
    }

    #[test]
    fn every_frame_reaches_every_other_endpoint_in_order() {
        let bus = VirtualBus::new();
        let (mut a, mut b, mut c) = (bus.endpoint(), bus.endpoint(), bus.endpoint());
        a.send(&frame(1, &[1])).unwrap();
        b.send(&frame(2, &[2])).unwrap();
        assert_eq!(a.recv().unwrap(), Some(BusEvent::Frame(frame(2, &[2]))));
        assert_eq!(a.recv().unwrap(), None);
        assert_eq!(b.recv().unwrap(), Some(BusEvent::Frame(frame(1, &[1]))));
        assert_eq!(b.recv().unwrap(), None);
        assert_eq!(c.recv().unwrap(), Some(BusEvent::Frame(frame(1, &[1]))));
        assert_eq!(c.recv().unwrap(), Some(BusEvent::Frame(frame(2, &[2]))));
        assert_eq!(c.recv().unwrap(), None);
        assert_eq!(bus.frames(), 2);
    }

    #[test]
    fn faults_reach_everyone_and_bus_off_blocks_sending() {
        let bus = VirtualBus::new();
        let (mut a, mut b) = (bus.endpoint(), bus.endpoint());
        bus.error_frame();
        assert_eq!(a.recv().unwrap(), Some(BusEvent::ErrorFrame));
        assert_eq!(b.recv().unwrap(), Some(BusEvent::ErrorFrame));
        bus.set_bus_off(true);
        assert_eq!(a.send(&frame(1, &[])), Err(BusError::BusOff));
        assert_eq!(a.recv().unwrap(), Some(BusEvent::BusOff));
        assert_eq!(b.recv().unwrap(), Some(BusEvent::BusOff));
        assert_eq!(b.recv().unwrap(), None, "nothing was carried");
        bus.set_bus_off(false);
        assert_eq!(a.recv().unwrap(), Some(BusEvent::Restarted));
        a.send(&frame(1, &[])).unwrap();
        assert_eq!(b.recv().unwrap(), Some(BusEvent::Restarted));
        assert_eq!(b.recv().unwrap(), Some(BusEvent::Frame(frame(1, &[]))));
    }

    #[test]
    fn corruption_flips_the_chosen_byte_of_the_next_frames_only() {
        let bus = VirtualBus::new();
        let (mut a, mut b) = (bus.endpoint(), bus.endpoint());
        bus.corrupt_next(1, 1, 0x80);
        a.send(&frame(5, &[0x11, 0x22])).unwrap();
        a.send(&frame(5, &[0x11, 0x22])).unwrap();
        assert_eq!(
            b.recv().unwrap(),
            Some(BusEvent::Frame(frame(5, &[0x11, 0xA2])))
        );
        assert_eq!(
            b.recv().unwrap(),
            Some(BusEvent::Frame(frame(5, &[0x11, 0x22])))
        );
    }

    #[test]
    fn a_dropped_endpoint_receives_nothing_more_and_the_queue_is_bounded() {
        let bus = VirtualBus::new();
        let mut a = bus.endpoint();
        let b = bus.endpoint();
        drop(b);
        a.send(&frame(1, &[])).unwrap();
        let mut c = bus.endpoint();
        for _ in 0..VIRTUAL_QUEUE_CAPACITY + 10 {
            a.send(&frame(1, &[])).unwrap();
        }
        assert_eq!(bus.overflows(), 10);
        let mut n = 0;
        while c.recv().unwrap().is_some() {
            n += 1;
        }
        assert_eq!(n, VIRTUAL_QUEUE_CAPACITY);
    }
}
