//! The transport layer's one error type: what iceoryx2 refused, and every way a received
//! sample can fail its checks. Its own module so that run isolation (`run`) and the transport
//! (`transport`) can both name it without importing each other.

use std::time::Duration;

/// Errors of the transport layer.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// A service, node or prefix name was refused by iceoryx2.
    #[error("name {name:?} is not a valid iceoryx2 name: {reason}")]
    Name { name: String, reason: String },
    /// An iceoryx2 operation failed.
    #[error("iceoryx2 failed to {op}: {detail}")]
    Iceoryx { op: &'static str, detail: String },
    /// A received sample was written with another wire version; it was dropped, not read.
    #[error("refused a {service} sample from wire version {got} (this build speaks wire version {expected}); rebuild both sides from the same dribble-core")]
    WireVersion { service: &'static str, expected: u32, got: u32 },
    /// A received sample describes another payload layout; it was dropped, not read.
    #[error("refused a {service} sample with layout hash {got:#018x} (expected {expected:#018x}): the sender uses another observation/parameter layout")]
    LayoutHash { service: &'static str, expected: u64, got: u64 },
    /// A received sample's length disagrees with its header or the expected length.
    #[error("refused a {service} sample of {got} floats (expected {expected})")]
    Length { service: &'static str, expected: usize, got: usize },
    /// A received sample's checksum does not match its payload.
    #[error("refused a {service} sample whose checksum {got:#018x} does not match its payload ({expected:#018x})")]
    Checksum { service: &'static str, expected: u64, got: u64 },
    /// A received sample names a curriculum stage that does not exist.
    #[error("refused a {service} sample of curriculum stage {got} (the stages are 1 and 2; 0 when unset)")]
    Stage { service: &'static str, got: u32 },
    /// A spec value is out of range.
    #[error("{field} = {value} is not allowed: {allowed}")]
    Spec { field: &'static str, value: String, allowed: &'static str },
    /// A publisher waited in vain for its subscriber.
    #[error("no subscriber on {service} after {waited:?}")]
    NoSubscriber { service: &'static str, waited: Duration },
    /// SIGINT or SIGTERM was received while waiting.
    #[error("termination requested")]
    Terminated,
}
