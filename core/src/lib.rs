//! The one authority on what crosses a process boundary in dribble: wire layouts with versions,
//! service names, per-run isolation, the task table and config, and the iceoryx2 zero-copy
//! transport built on them.

pub mod camera;
pub mod config;
pub mod curriculum;
pub mod dribble;
pub mod env_counts;
pub mod evaluation;
pub mod every;
pub mod fonts;
pub mod heartbeat;
pub mod metrics_csv;
pub mod mirror;
pub mod randomization;
pub mod rng;
pub mod robot_io;
pub mod robot_model;
pub mod rollout;
pub mod run;
pub mod signals;
pub mod stages;
pub mod task;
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
pub use task::{TaskKind, TaskSpec};
pub use transport::{
    Backpressure, RolloutPublisher, RolloutSample, RolloutSpec, RolloutSubscriber, Transport, TransportError, WeightsPublisher,
    WeightsSample, WeightsSpec, WeightsSubscriber,
};
pub use wire::{RolloutHeader, WeightsHeader, WIRE_VERSION};
