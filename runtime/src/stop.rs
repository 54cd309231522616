//! SIGINT / SIGTERM: a latched stop request every loop polls.
//!
//! iceoryx2's signal handler records the last signal and hands it out once; this module
//! fetches it and latches it, so every part of a process sees the request. Nothing else in
//! a process may consume the signal (WaitSets are built with signal handling disabled).

use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2_bb_posix::signal::SignalHandler;

static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the handlers (SIGINT and SIGTERM no longer kill the process at once).
pub fn install() {
    let _ = requested();
}

/// True once SIGINT or SIGTERM arrived (or [`request`] was called).
#[inline]
pub fn requested() -> bool {
    if STOP.load(Ordering::Relaxed) {
        return true;
    }
    if SignalHandler::termination_requested() {
        STOP.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// Requests a stop from inside the process.
pub fn request() {
    STOP.store(true, Ordering::Relaxed);
}
