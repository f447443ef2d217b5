//! Waiting on several inputs at once: an iceoryx2 `WaitSet` over the event listeners of local
//! inputs and the eventfds of remote ones. The process sleeps in the kernel (epoll) until one of
//! them is signalled or the timeout passes: no busy loop.

use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSetAttachmentError, WaitSetRunResult};

use crate::local::{LocalBytesSubscriber, LocalSubscriber, SubPort};
use crate::remote::RemoteSubscriber;

/// Waiting failed.
#[derive(Debug, thiserror::Error)]
#[error("waiting on inputs: {0}")]
pub struct WaitError(String);

/// How a [`WaitList::wait`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// This many inputs were ready (and handed to the callback).
    Ready(usize),
    /// The timeout passed with no input ready.
    Timeout,
    /// A signal interrupted the wait.
    Interrupted,
}

/// Owns the iceoryx2 `WaitSet`; [`Waiter::list`] attaches inputs to it.
#[derive(Debug)]
pub struct Waiter {
    waitset: WaitSet<ipc::Service>,
}

impl Waiter {
    /// A waiter (signal handling is left to the process: `SignalHandlingMode::Disabled`).
    pub fn new() -> Result<Self, WaitError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| WaitError(format!("creating the WaitSet: {e:?}")))?;
        Ok(Self { waitset })
    }

    /// An empty list of inputs to wait on.
    pub fn list(&self) -> WaitList<'_> {
        WaitList {
            waitset: &self.waitset,
            entries: Vec::new(),
        }
    }
}

enum Source<'w> {
    Local(&'w SubPort),
    Remote(&'w RemoteSubscriber),
}

struct Entry<'w> {
    id: WaitSetAttachmentId<ipc::Service>,
    source: Source<'w>,
    _guard: WaitSetGuard<'w, 'w, ipc::Service>,
}

/// Inputs attached to a [`Waiter`], numbered from 0 in the order they were added.
pub struct WaitList<'w> {
    waitset: &'w WaitSet<ipc::Service>,
    entries: Vec<Entry<'w>>,
}

impl std::fmt::Debug for WaitList<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WaitList")
            .field("inputs", &self.entries.len())
            .finish()
    }
}

impl<'w> WaitList<'w> {
    fn push(
        &mut self,
        guard: Result<WaitSetGuard<'w, 'w, ipc::Service>, WaitSetAttachmentError>,
        source: Source<'w>,
    ) -> Result<usize, WaitError> {
        let guard = guard.map_err(|e| WaitError(format!("attaching an input: {e:?}")))?;
        let id = WaitSetAttachmentId::from_guard(&guard);
        self.entries.push(Entry {
            id,
            source,
            _guard: guard,
        });
        Ok(self.entries.len() - 1)
    }

    /// Adds a local message input; returns its index.
    pub fn add_local(&mut self, sub: &'w LocalSubscriber) -> Result<usize, WaitError> {
        let guard = self.waitset.attach_notification(&sub.port.listener);
        self.push(guard, Source::Local(&sub.port))
    }

    /// Adds a local raw byte input; returns its index.
    pub fn add_local_bytes(&mut self, sub: &'w LocalBytesSubscriber) -> Result<usize, WaitError> {
        let guard = self.waitset.attach_notification(&sub.port.listener);
        self.push(guard, Source::Local(&sub.port))
    }

    /// Adds a remote input; returns its index.
    pub fn add_remote(&mut self, sub: &'w RemoteSubscriber) -> Result<usize, WaitError> {
        let guard = self.waitset.attach_notification(&sub.wake);
        self.push(guard, Source::Remote(sub))
    }

    /// The number of inputs.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no input was added.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Blocks until at least one input is signalled or `timeout` passes, then calls `on_ready`
    /// with the index of each signalled input: drain it there with `receive` / `try_recv` until
    /// empty. `on_ready` may be called twice for one input in one wait (when a message arrived
    /// while it was being drained); an input may then have nothing left to receive.
    pub fn wait(
        &self,
        timeout: Duration,
        mut on_ready: impl FnMut(usize),
    ) -> Result<WaitOutcome, WaitError> {
        if self.entries.is_empty() {
            std::thread::sleep(timeout);
            return Ok(WaitOutcome::Timeout);
        }
        let mut ready = 0;
        let result = self
            .waitset
            .wait_and_process_once_with_timeout(
                |id| {
                    if let Some((i, e)) = self.entries.iter().enumerate().find(|(_, e)| e.id == id)
                    {
                        ready += 1;
                        // The input is handed over first and its signal consumed after, off the
                        // path of the message that woke us. A message that arrived in between
                        // had its signal consumed too, so look again and hand the input over
                        // once more if something is waiting (signals follow their messages, so
                        // nothing can be left behind unsignalled).
                        on_ready(i);
                        let again = match e.source {
                            Source::Local(port) => {
                                port.consume_notifications();
                                port.has_samples()
                            }
                            Source::Remote(sub) => {
                                sub.consume_notifications();
                                sub.has_queued()
                            }
                        };
                        if again {
                            on_ready(i);
                        }
                    }
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(|e| WaitError(format!("{e:?}")))?;
        Ok(match result {
            WaitSetRunResult::Interrupt | WaitSetRunResult::TerminationRequest => {
                WaitOutcome::Interrupted
            }
            _ if ready > 0 => WaitOutcome::Ready(ready),
            _ => WaitOutcome::Timeout,
        })
    }
}
