//! The one way dribble processes learn of SIGINT and SIGTERM: a latch per process, set by our
//! own handler and never cleared, read by everyone.
//!
//! iceoryx2 keeps the last signal in a flag that every read clears, and its own waits read it
//! (a wait returns `InterruptSignal`): whichever wait saw a signal first swallowed it, and a
//! worker could take a Ctrl-C for a failure. [`install`] lets iceoryx2 register its handler
//! first, then puts ours in front of it for SIGINT and SIGTERM: ours sets the latch, counts the
//! signal and calls iceoryx2's, so its waits still wake at once. Call it first thing in `main`
//! (the transport calls it too, for processes that forget).

use std::sync::atomic::{AtomicBool, AtomicU32, AtomicUsize, Ordering};
use std::sync::Once;

use iceoryx2_bb_posix::signal::SignalHandler;

static REQUESTED: AtomicBool = AtomicBool::new(false);
static COUNT: AtomicU32 = AtomicU32::new(0);
/// The last signal received (0: none).
static LAST: AtomicU32 = AtomicU32::new(0);
/// iceoryx2's handler for SIGINT and SIGTERM (a `sighandler_t`; 0 when there was none).
static PREVIOUS: [AtomicUsize; 2] = [AtomicUsize::new(0), AtomicUsize::new(0)];
static INSTALL: Once = Once::new();

const SIGNALS: [libc::c_int; 2] = [libc::SIGINT, libc::SIGTERM];

extern "C" fn on_signal(signal: libc::c_int) {
    // Async-signal-safe: atomics, and iceoryx2's handler, which stores one atomic.
    REQUESTED.store(true, Ordering::SeqCst);
    COUNT.fetch_add(1, Ordering::SeqCst);
    LAST.store(signal as u32, Ordering::SeqCst);
    let k = usize::from(signal != libc::SIGINT);
    let previous = PREVIOUS[k].load(Ordering::SeqCst);
    if previous != 0 && previous != libc::SIG_DFL && previous != libc::SIG_IGN {
        // SAFETY: `previous` is the handler sigaction reported for this signal (a plain
        // handler: iceoryx2 registers without SA_SIGINFO).
        let f: extern "C" fn(libc::c_int) = unsafe { std::mem::transmute(previous) };
        f(signal);
    }
}

/// Installs the latch for SIGINT and SIGTERM in front of iceoryx2's handler (idempotent).
pub fn install() {
    INSTALL.call_once(|| {
        // iceoryx2 registers its handlers on first use; let it do so now, then come first.
        if SignalHandler::termination_requested() {
            REQUESTED.store(true, Ordering::SeqCst);
            COUNT.fetch_add(1, Ordering::SeqCst);
        }
        for (k, &signal) in SIGNALS.iter().enumerate() {
            // SAFETY: a zeroed sigaction with our handler and an empty mask is valid input;
            // `old` receives the previous action.
            unsafe {
                let mut action: libc::sigaction = std::mem::zeroed();
                action.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                action.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut action.sa_mask);
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(signal, &action, &mut old) == 0 && old.sa_flags & libc::SA_SIGINFO == 0 {
                    PREVIOUS[k].store(old.sa_sigaction, Ordering::SeqCst);
                }
            }
        }
        // The broker starts its children with both blocked (so that one sent before this point
        // waits instead of killing the process): deliver what is pending now.
        // SAFETY: a sigset built from an empty one; changes this thread's mask only.
        unsafe {
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            for &signal in &SIGNALS {
                libc::sigaddset(&mut set, signal);
            }
            libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
        }
    });
}

/// True once SIGINT or SIGTERM has been received by this process (never cleared).
#[must_use]
pub fn termination_requested() -> bool {
    install();
    REQUESTED.load(Ordering::SeqCst)
}

/// How many SIGINTs and SIGTERMs this process has received (a second one makes a stop
/// immediate).
#[must_use]
pub fn count() -> u32 {
    COUNT.load(Ordering::SeqCst)
}

/// The last of them, by name ("SIGINT", "SIGTERM"; `None` before any).
#[must_use]
pub fn last() -> Option<&'static str> {
    match LAST.load(Ordering::SeqCst) as libc::c_int {
        libc::SIGINT => Some("SIGINT"),
        libc::SIGTERM => Some("SIGTERM"),
        _ => None,
    }
}
