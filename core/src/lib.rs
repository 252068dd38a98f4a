//! The one authority on what crosses a process boundary in dribble: wire layouts with versions,
//! service names, per-run isolation, the iceoryx2 zero-copy transport built on them, the robot
//! interface (messages, the robot model, the camera's geometry) and the config plumbing. The
//! task itself — its config, observations, rewards, curricula, evaluations — is `dribble-task`.

pub mod camera;
pub mod check;
pub mod env_counts;
pub mod error;
pub mod every;
pub mod fonts;
pub mod heartbeat;
pub mod metrics_csv;
pub mod rng;
pub mod robot_io;
pub mod robot_model;
pub mod rollout;
pub mod run;
pub mod signals;
pub mod stages;
pub mod transport;
pub mod wire;

pub use run::{RunId, RunIdError};

/// `println!` that never panics: with stdout closed (the reader of a pipe gone, as `tee` after
/// the Ctrl-C that also stops the run) the line is lost, not the process.
#[macro_export]
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `print!` that never panics (see [`say!`]): a line built in parts, or text that ends in its own
/// newline.
#[macro_export]
macro_rules! say_part {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let mut out = std::io::stdout();
        let _ = write!(out, $($t)*);
        let _ = out.flush();
    }};
}

/// `eprint!` that never panics (see [`say!`]): a status line redrawn in place (`\r`).
#[macro_export]
macro_rules! note_part {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stderr(), $($t)*);
    }};
}

/// `eprintln!` that never panics (see [`say!`]).
#[macro_export]
macro_rules! note {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}
pub use error::TransportError;
pub use transport::{
    Backpressure, RolloutPublisher, RolloutSample, RolloutSpec, RolloutSubscriber, Transport, WeightsPublisher, WeightsSample, WeightsSpec,
    WeightsSubscriber,
};
pub use wire::{RolloutHeader, WeightsHeader, WIRE_VERSION};
