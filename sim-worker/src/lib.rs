//! Simulation workers: vectorised environments behind one interface (`env`), and the worker
//! process that steps them with batched actor inference and streams rollout chunks (`worker`).

pub mod ball;
pub mod dribble;
pub mod env;
pub mod pendulum;
pub mod playback;
pub mod protocols;
pub mod randomization;
pub mod render;
pub mod robot;
pub mod robot_side;
pub mod t1;
pub mod t1_stand;
pub mod worker;

/// CPU seconds this process has used (all threads; `CLOCK_PROCESS_CPUTIME_ID`): what the
/// benchmarks divide simulated time by.
#[must_use]
pub fn process_cpu_seconds() -> f64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe {
        libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts);
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
