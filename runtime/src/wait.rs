//! The wait strategies: `spin`, `yield`, `event` (an iceoryx2 event through a WaitSet) and
//! `park` (poll briefly, then sleep on the role's [`doorbell`](crate::doorbell)).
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
use crate::doorbell::Bell;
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
    /// `park`: this role's doorbell and how it waits before sleeping on it.
    park: Option<Park>,
}

/// How a `park` waiter waits: it polls for `spin_ns`, then yields for up to `yield_ns`, then
/// sleeps on its doorbell until `batch` rings came. A yield that takes longer than
/// [`CONTENDED_YIELD_NS`] means another thread holds the core: yielding then hands the core
/// to it for a whole time slice, so for [`CONTENDED_HOLD_NS`] the waiter sleeps right after
/// its spin, and a peer's ring wakes it as soon as its data is there. One long yield is not
/// yet contention (a peer on the same core may have had a long cycle, the recorder's writer
/// a chunk to compress): many among few short ones are.
#[derive(Debug)]
pub struct Park {
    bell: Bell,
    batch: std::cell::Cell<u32>,
    spin_ns: u64,
    yield_ns: u64,
    /// Until when (CLOCK_MONOTONIC, ns) the core is taken to be contended.
    contended_until_ns: std::cell::Cell<u64>,
    /// The leaky bucket of long yields.
    long_yields: std::cell::Cell<u32>,
}

impl Park {
    /// Park on `bell` after `spin_ns` of polling and `yield_ns` of yielding, woken after
    /// `batch` rings.
    pub fn new(bell: Bell, batch: u32, spin_ns: u64, yield_ns: u64) -> Self {
        Self {
            bell,
            batch: std::cell::Cell::new(batch.max(1)),
            spin_ns,
            yield_ns,
            contended_until_ns: std::cell::Cell::new(0),
            long_yields: std::cell::Cell::new(0),
        }
    }

    /// Counts a yield that took `took_ns` and ended at `now_ns`: a leaky bucket, +2 for a
    /// long one, −1 for a short one, contended at [`CONTENDED_BUCKET`] (so one in three
    /// yields long for a while is contention; a long one now and then is not).
    fn yielded(&self, took_ns: u64, now_ns: u64) {
        let b = self.long_yields.get();
        if took_ns <= CONTENDED_YIELD_NS {
            self.long_yields.set(b.saturating_sub(1));
        } else if b + 2 >= CONTENDED_BUCKET {
            self.contended_until_ns.set(now_ns + CONTENDED_HOLD_NS);
            self.long_yields.set(0);
        } else {
            self.long_yields.set(b + 2);
        }
    }

    /// One step of a wait that began at `since_ns` (0: it begins now; set back to 0 after a
    /// sleep, so the next step polls fast again): a spin, a yield, or a sleep on the bell
    /// until `batch` rings, `deadline_ns` or [`MAX_SLEEP_NS`]. Returns what `poll` gave when
    /// the sleep checked it.
    #[inline]
    pub fn pause<T, E>(
        &self,
        since_ns: &mut u64,
        deadline_ns: Option<u64>,
        poll: impl FnOnce() -> Result<Option<T>, E>,
    ) -> Result<Option<T>, E> {
        let now = monotonic_ns();
        if *since_ns == 0 {
            *since_ns = now;
        }
        let waited = now - *since_ns;
        if waited < self.spin_ns {
            core::hint::spin_loop();
            return Ok(None);
        }
        if waited < self.spin_ns + self.yield_ns && !self.contended(now) {
            std::thread::yield_now();
            let after = monotonic_ns();
            self.yielded(after - now, after);
            return Ok(None);
        }
        let left = deadline_ns.map_or(MAX_SLEEP_NS, |d| d.saturating_sub(now));
        let got = self
            .bell
            .sleep(self.batch.get(), left.clamp(1, MAX_SLEEP_NS), poll);
        *since_ns = 0;
        got
    }

    /// From now on a sleep lasts until `batch` rings (at least 1): a reader that knows how
    /// many samples it can take before anyone waits for it sets this as it goes.
    pub fn set_batch(&self, batch: u32) {
        self.batch.set(batch.max(1));
    }

    /// Whether the core is taken to be contended at `now_ns`.
    fn contended(&self, now_ns: u64) -> bool {
        now_ns < self.contended_until_ns.get()
    }
}

/// A yield longer than this may have been a time slice given to another thread, ns.
pub const CONTENDED_YIELD_NS: u64 = 200_000;
/// The level of the long-yield bucket at which the core is taken to be contended.
pub const CONTENDED_BUCKET: u32 = 8;
/// How long after such a yield a `park` waiter skips its yield phase, ns.
pub const CONTENDED_HOLD_NS: u64 = 250_000_000;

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
            park: None,
        }
    }

    /// With `park`: how it parks. Without, `park` polls and yields.
    pub fn with_park(mut self, park: Park) -> Self {
        self.park = Some(park);
        self
    }

    /// With `park`: how many rings the next sleeps wait for (see [`Park::set_batch`]); no
    /// effect with another strategy.
    pub fn set_park_batch(&self, batch: u32) {
        if let Some(p) = &self.park {
            p.set_batch(batch);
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
        let mut park_since_ns = 0;
        loop {
            if let Some(v) = poll().map_err(Into::into)? {
                return Ok(Waited::Got(v));
            }
            spins = spins.wrapping_add(1);
            // The clock and the stop flag cost tens of ns: read them every 16 polls.
            if spins.is_multiple_of(16) || !self.polls_fast() {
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
                WaitStrategy::Park => match &self.park {
                    Some(park) => {
                        let got = park.pause(&mut park_since_ns, deadline_ns, &mut poll);
                        if let Some(v) = got.map_err(Into::into)? {
                            return Ok(Waited::Got(v));
                        }
                    }
                    None => std::thread::yield_now(),
                },
            }
        }
    }

    /// Polls without a system call in between (the clock is then read every 16 polls).
    fn polls_fast(&self) -> bool {
        matches!(self.strategy, WaitStrategy::Spin)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::doorbell::Doorbells;
    use protocol::services::Role;

    fn park() -> Park {
        let bells = Doorbells::open(&format!("wait-{}", std::process::id())).unwrap();
        bells.unlink();
        Park::new(bells.bell(Role::Plant), 1, 0, 500_000)
    }

    const LONG: u64 = CONTENDED_YIELD_NS + 1;
    const SHORT: u64 = 2_000;

    #[test]
    fn a_long_yield_now_and_then_is_not_contention() {
        let p = park();
        let mut now = 1_000_000;
        for i in 0..10_000 {
            now += 10_000;
            p.yielded(if i % 3 == 0 { LONG } else { SHORT }, now);
            assert!(!p.contended(now), "yield {i}");
        }
    }

    #[test]
    fn long_yields_among_few_short_ones_are_contention_for_a_while() {
        let p = park();
        let mut now = 1_000_000;
        // A busy core: every other yield gives a whole time slice away; within a few
        // dozen ms that is contention.
        let mut i = 0;
        while !p.contended(now) {
            now += 3_000_000;
            p.yielded(if i % 2 == 0 { LONG } else { SHORT }, now);
            i += 1;
            assert!(i <= 16, "not contended after {i} yields");
        }
        assert!(p.contended(now + CONTENDED_HOLD_NS - 1));
        assert!(!p.contended(now + CONTENDED_HOLD_NS));
    }
}
