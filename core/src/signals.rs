//! The one way dribble processes learn of SIGINT and SIGTERM: iceoryx2's signal handler (which
//! every process with a transport node installs anyway), latched here so that several callers
//! in one process all see the request (the handler's own flag is cleared on every read).

use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2_bb_posix::signal::SignalHandler;

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Installs the handlers for SIGINT and SIGTERM (idempotent); call early in `main` of processes
/// that have no transport node.
pub fn install() {
    // The first call of the handler registers it; nothing has been received yet.
    if SignalHandler::termination_requested() {
        REQUESTED.store(true, Ordering::SeqCst);
    }
}

/// True once SIGINT or SIGTERM has been received by this process.
#[must_use]
pub fn termination_requested() -> bool {
    if SignalHandler::termination_requested() {
        REQUESTED.store(true, Ordering::SeqCst);
    }
    REQUESTED.load(Ordering::SeqCst)
}
