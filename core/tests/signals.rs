//! The signal latch in a process of its own (raising SIGTERM here must not reach other tests).

use dribble_core::signals;

#[test]
fn a_signal_is_latched_for_every_reader_and_iceoryx2_still_sees_it() {
    use iceoryx2_bb_posix::signal::SignalHandler;
    signals::install();
    assert!(!signals::termination_requested());
    assert_eq!((signals::count(), signals::last()), (0, None));
    // SAFETY: raising SIGTERM in this process, whose handler is ours.
    unsafe { libc::raise(libc::SIGTERM) };
    // iceoryx2's read-and-clear flag saw it too (its waits wake at once) ...
    assert!(SignalHandler::termination_requested(), "iceoryx2's handler was called");
    assert!(!SignalHandler::termination_requested(), "iceoryx2's flag clears on read");
    // ... and clearing that changes nothing here.
    for _ in 0..3 {
        assert!(signals::termination_requested(), "ours never clears");
    }
    assert_eq!((signals::count(), signals::last()), (1, Some("SIGTERM")));
    // SAFETY: as above.
    unsafe { libc::raise(libc::SIGINT) };
    assert_eq!((signals::count(), signals::last()), (2, Some("SIGINT")), "a second signal is counted");
}
