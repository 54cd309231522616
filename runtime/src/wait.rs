//! The wait strategies: `spin`, `yield` and `event` (an iceoryx2 event through a WaitSet).
//!
//! A process waits for a condition it polls itself (a sample with the right cycle in a
//! subscriber); the strategy only decides what happens between polls. With `event` the
//! publisher of what it waits for notifies the process's wake-up event after sending; a
//! notification that comes between the poll and the wait is kept by the event, so no wake-up
//! is lost.

use std::time::Duration;

use iceoryx2::prelude::*;

use crate::WaitStrategy;
use crate::clock::monotonic_ns;
use crate::ports::Listener;

/// The WaitSet type.
pub type Waitset = WaitSet<ipc::Service>;

/// How a wait ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Waited<T> {
    /// The condition held and gave this.
    Got(T),
    /// The deadline passed first.
    Timeout,
    /// SIGINT/SIGTERM arrived.
    Stop,
}

/// What went wrong with a WaitSet; the iceoryx2 error is the source.
#[derive(Debug, thiserror::Error)]
pub enum WaitError {
    /// It could not be created.
    #[error("cannot create a WaitSet")]
    Create(#[source] iceoryx2::waitset::WaitSetCreateError),
    /// The wake-up listener could not be attached.
    #[error("cannot attach the wake-up listener")]
    Attach(#[source] iceoryx2::waitset::WaitSetAttachmentError),
    /// A wait failed.
    #[error("WaitSet wait failed")]
    Wait(#[source] iceoryx2::waitset::WaitSetRunError),
}

/// A WaitSet that leaves SIGINT/SIGTERM to [`crate::stop`].
pub fn waitset() -> Result<Waitset, WaitError> {
    WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(WaitError::Create)
}

/// Waits between polls with one strategy.
#[derive(Debug)]
pub struct Waiter<'a> {
    strategy: WaitStrategy,
    waitset: &'a Waitset,
    listener: &'a Listener,
}

/// Longest single sleep in `event` mode, so a stop request is seen within this.
const MAX_SLEEP_NS: u64 = 10_000_000;

impl<'a> Waiter<'a> {
    /// A waiter; for `event` the listener must be attached to the WaitSet (see
    /// [`Waitset::attach_notification`]) for as long as the waiter is used.
    pub fn new(strategy: WaitStrategy, waitset: &'a Waitset, listener: &'a Listener) -> Self {
        Self {
            strategy,
            waitset,
            listener,
        }
    }

    /// The strategy.
    pub fn strategy(&self) -> WaitStrategy {
        self.strategy
    }

    /// Polls `poll` until it gives a value, CLOCK_MONOTONIC passes `deadline_ns`, or a stop
    /// is requested.
    #[inline]
    pub fn until<T, E: Into<anyhow::Error>>(
        &self,
        deadline_ns: Option<u64>,
        mut poll: impl FnMut() -> Result<Option<T>, E>,
    ) -> anyhow::Result<Waited<T>> {
        let mut spins: u32 = 0;
        loop {
            if let Some(v) = poll().map_err(Into::into)? {
                return Ok(Waited::Got(v));
            }
            spins = spins.wrapping_add(1);
            // The clock and the stop flag cost tens of ns: read them every 16 polls.
            if spins.is_multiple_of(16) || self.strategy != WaitStrategy::Spin {
                if crate::stop::requested() {
                    return Ok(Waited::Stop);
                }
                if let Some(d) = deadline_ns
                    && monotonic_ns() >= d
                {
                    return Ok(Waited::Timeout);
                }
            }
            match self.strategy {
                WaitStrategy::Spin => core::hint::spin_loop(),
                WaitStrategy::Yield => std::thread::yield_now(),
                WaitStrategy::Event => self.sleep(deadline_ns)?,
            }
        }
    }

    fn sleep(&self, deadline_ns: Option<u64>) -> Result<(), WaitError> {
        let now = monotonic_ns();
        let left = deadline_ns.map_or(MAX_SLEEP_NS, |d| d.saturating_sub(now));
        let timeout = Duration::from_nanos(left.clamp(1, MAX_SLEEP_NS));
        let listener = self.listener;
        self.waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    // Drain the notifications; the caller polls the data itself.
                    let _ = listener.try_wait(|_| {});
                    CallbackProgression::Continue
                },
                timeout,
            )
            .map_err(WaitError::Wait)?;
        Ok(())
    }
}

/// Waits (1 ms polls) until `ready` holds; errors after `timeout_s` naming `what`, or on a
/// stop request.
pub fn connect(
    timeout_s: f64,
    what: &str,
    mut ready: impl FnMut() -> anyhow::Result<bool>,
) -> anyhow::Result<()> {
    let deadline = monotonic_ns() + (timeout_s * 1e9) as u64;
    loop {
        if ready()? {
            return Ok(());
        }
        if crate::stop::requested() {
            anyhow::bail!("stopped while waiting for {what}");
        }
        if monotonic_ns() >= deadline {
            anyhow::bail!("{what}: not connected after {timeout_s} s");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The listener attached to the WaitSet when the strategy is `event` (keep the guard).
pub fn attach<'w, 'l>(
    waitset: &'w Waitset,
    listener: &'l Listener,
    strategy: WaitStrategy,
) -> Result<Option<WaitSetGuard<'w, 'l, ipc::Service>>, WaitError> {
    if strategy != WaitStrategy::Event {
        return Ok(None);
    }
    waitset
        .attach_notification(listener)
        .map(Some)
        .map_err(WaitError::Attach)
}
