//! The robot interface: the four services between a robot (or a simulator standing in for it)
//! and the `deploy` controller, as fixed C layouts any language can speak.
//!
//! | service | writer → reader | message |
//! |---|---|---|
//! | `robot/<name>/state` | robot → deploy | [`RobotState`]: q, q̇, τ, IMU |
//! | `robot/<name>/ball` | robot → deploy | [`BallDetection`]: one camera frame's detection |
//! | `robot/<name>/command` | operator → deploy | [`OperatorCommand`]: vx, vy, buttons |
//! | `robot/<name>/joint_targets` | deploy → robot | [`JointTargets`]: q*, kp, kd, mode |
//!
//! Each message is one `#[repr(C)]` struct without implicit padding (sizes asserted below and in
//! `docs/ROBOT_INTERFACE.md`), beginning with a [`MsgHeader`] that carries
//! [`ROBOT_INTERFACE_VERSION`]. iceoryx2 refuses to connect two sides whose type name, size or
//! alignment differ ([`open_error`] names both layouts); a message of another version is refused
//! and counted by [`RobotSubscriber`]. Each pub-sub service is paired with an event service of the
//! same name, so readers block in the kernel until something arrives. Time stamps are
//! `CLOCK_MONOTONIC` nanoseconds ([`monotonic_ns`]; Python: `time.monotonic_ns()`).

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::error::TransportError;
use crate::run::RunId;
use crate::transport::Transport;

/// Version of every message layout in this module; bump it on any change of a field.
pub const ROBOT_INTERFACE_VERSION: u32 = 1;
/// Joint arrays hold this many entries; `n_joints` says how many are used.
pub const MAX_JOINTS: usize = 32;

/// `BallDetection::kind`: the frame did not find the ball.
pub const DETECTION_NONE: u32 = 0;
/// `BallDetection::kind`: `pixel` holds the ball's centre and radius in the image.
pub const DETECTION_PIXEL: u32 = 1;
/// `BallDetection::kind`: `position` holds the ball's centre in the optical frame.
pub const DETECTION_POSITION: u32 = 2;

/// `OperatorCommand::buttons` bit: emergency stop (deploy goes to damping and exits).
pub const BUTTON_ESTOP: u32 = 1;
/// `OperatorCommand::buttons` bit: damping while set; when it clears, deploy ramps back to the
/// default pose and the policy takes over again (the operator's policy/damping switch).
pub const BUTTON_DAMP: u32 = 2;

/// `JointTargets::mode`: kp = 0, kd = damping gain; the robot goes limp slowly.
pub const MODE_DAMPING: u32 = 0;
/// `JointTargets::mode`: interpolating from the pose at hand-over to the default pose.
pub const MODE_RAMP: u32 = 1;
/// `JointTargets::mode`: the policy's targets.
pub const MODE_POLICY: u32 = 2;

/// Now on `CLOCK_MONOTONIC`, ns (the clock of every time stamp here).
#[must_use]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Percentiles p50, p99 and the maximum of `xs` (NaN when empty): the latency statistics of
/// both sides.
#[must_use]
pub fn percentiles(xs: &[f64]) -> [f64; 3] {
    if xs.is_empty() {
        return [f64::NAN; 3];
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    [at(0.5), at(0.99), v[v.len() - 1]]
}

/// The first field of every message.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::robot::MsgHeader")]
pub struct MsgHeader {
    /// [`ROBOT_INTERFACE_VERSION`] of the writer.
    pub version: u32,
    /// Size of the whole message, bytes (a second layout check for hand-written clients).
    pub size: u32,
    /// Per-writer sequence number, +1 per message.
    pub seq: u64,
    /// When the message was written, `CLOCK_MONOTONIC` ns.
    pub stamp_ns: u64,
}

/// The robot's proprioception at one instant.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::robot::RobotState")]
pub struct RobotState {
    /// Header.
    pub header: MsgHeader,
    /// Joints used in `q`, `dq`, `tau`, in the robot config's joint order.
    pub n_joints: u32,
    /// Reserved, 0.
    pub flags: u32,
    /// Joint positions, rad.
    pub q: [f32; MAX_JOINTS],
    /// Joint velocities, rad/s.
    pub dq: [f32; MAX_JOINTS],
    /// Joint torques, N·m.
    pub tau: [f32; MAX_JOINTS],
    /// Trunk orientation in the world, quaternion x, y, z, w.
    pub imu_quat_xyzw: [f32; 4],
    /// Trunk angular velocity in the trunk frame, rad/s.
    pub imu_gyro: [f32; 3],
    /// Trunk linear acceleration in the trunk frame (gravity included), m/s².
    pub imu_acc: [f32; 3],
}

/// One camera frame's ball detection.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::robot::BallDetection")]
pub struct BallDetection {
    /// Header (`stamp_ns`: when the detection was published).
    pub header: MsgHeader,
    /// [`DETECTION_NONE`], [`DETECTION_PIXEL`] or [`DETECTION_POSITION`].
    pub kind: u32,
    /// Detector confidence, 0–1.
    pub confidence: f32,
    /// Ball centre u, v and radius in pixels (D455 colour image, 1280 × 720).
    pub pixel: [f32; 3],
    /// Ball centre in the optical frame (x right, y down, z forward), m.
    pub position: [f32; 3],
    /// When the frame was captured, `CLOCK_MONOTONIC` ns.
    pub capture_ns: u64,
}

/// The operator's command.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::robot::OperatorCommand")]
pub struct OperatorCommand {
    /// Header.
    pub header: MsgHeader,
    /// Target ball velocity, world x, m/s.
    pub vx: f32,
    /// Target ball velocity, world y, m/s.
    pub vy: f32,
    /// Bit set of `BUTTON_*`.
    pub buttons: u32,
    /// Reserved, 0.
    pub reserved: u32,
}

/// Joint position targets for the robot's PD law τ = kp·(q* − q) − kd·q̇.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("dribble::robot::JointTargets")]
pub struct JointTargets {
    /// Header.
    pub header: MsgHeader,
    /// [`MODE_DAMPING`], [`MODE_RAMP`] or [`MODE_POLICY`].
    pub mode: u32,
    /// Joints used, robot config order.
    pub n_joints: u32,
    /// `header.seq` of the state these targets answer (latency measurement).
    pub state_seq: u64,
    /// `header.stamp_ns` of that state.
    pub state_stamp_ns: u64,
    /// Position targets, rad.
    pub q: [f32; MAX_JOINTS],
    /// Stiffness, N·m/rad.
    pub kp: [f32; MAX_JOINTS],
    /// Damping, N·m·s/rad.
    pub kd: [f32; MAX_JOINTS],
}

const _: () = assert!(core::mem::size_of::<MsgHeader>() == 24);
const _: () = assert!(core::mem::size_of::<RobotState>() == 456);
const _: () = assert!(core::mem::size_of::<BallDetection>() == 64);
const _: () = assert!(core::mem::size_of::<OperatorCommand>() == 40);
const _: () = assert!(core::mem::size_of::<JointTargets>() == 432);

/// A message of the robot interface.
pub trait RobotMessage: Copy + std::fmt::Debug + ZeroCopySend + 'static {
    /// Service name below `robot/<name>/`.
    const SERVICE: &'static str;
    /// The `#[type_name]` (what other languages must name their struct).
    const TYPE_NAME: &'static str;
    /// An all-zero message with a fresh header.
    fn zeroed() -> Self;
    /// The header.
    fn header(&self) -> &MsgHeader;
    /// The header, mutably.
    fn header_mut(&mut self) -> &mut MsgHeader;
}

macro_rules! message {
    ($t:ty, $service:literal, $name:literal) => {
        impl RobotMessage for $t {
            const SERVICE: &'static str = $service;
            const TYPE_NAME: &'static str = $name;
            fn zeroed() -> Self {
                // SAFETY: every field is an integer, a float or an array of them: all-zero bits
                // are a valid value.
                let mut m: Self = unsafe { std::mem::zeroed() };
                m.header = MsgHeader { version: ROBOT_INTERFACE_VERSION, size: std::mem::size_of::<Self>() as u32, seq: 0, stamp_ns: 0 };
                m
            }
            fn header(&self) -> &MsgHeader {
                &self.header
            }
            fn header_mut(&mut self) -> &mut MsgHeader {
                &mut self.header
            }
        }
    };
}
message!(RobotState, "state", "dribble::robot::RobotState");
message!(BallDetection, "ball", "dribble::robot::BallDetection");
message!(OperatorCommand, "command", "dribble::robot::OperatorCommand");
message!(JointTargets, "joint_targets", "dribble::robot::JointTargets");

/// Errors of the robot interface.
#[derive(Debug, thiserror::Error)]
pub enum RobotIoError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The service exists with another message layout.
    #[error(
        "robot/{robot}/{service}: the other side speaks {theirs}; this build speaks {ours} (interface version {ROBOT_INTERFACE_VERSION}); rebuild or update one side (docs/ROBOT_INTERFACE.md)"
    )]
    Layout { robot: String, service: &'static str, ours: String, theirs: String },
    /// A message of another interface version arrived; it was refused.
    #[error(
        "robot/{robot}/{service}: refused a message of interface version {got} and size {size} bytes; this build speaks version {ROBOT_INTERFACE_VERSION}, {expected_size} bytes (docs/ROBOT_INTERFACE.md)"
    )]
    Version { robot: String, service: &'static str, got: u32, size: u32, expected_size: u32 },
}

type PubSubPorts<M> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, M, ()>;
type EventPorts = iceoryx2::service::port_factory::event::PortFactory<ipc::Service>;

fn ice<E: std::fmt::Debug>(op: &'static str) -> impl FnOnce(E) -> TransportError {
    move |e| TransportError::Iceoryx { op, detail: format!("{e:?}") }
}

/// One process's attachment to a robot: a node in the robot's domain (`--domain`, an iceoryx2
/// prefix as for runs: two robots or tests on one machine never see each other).
pub struct RobotLink {
    transport: Transport,
    robot: String,
}

impl std::fmt::Debug for RobotLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotLink").field("robot", &self.robot).finish_non_exhaustive()
    }
}

/// Publishers per robot service (one writer plus a spare, e.g. a second operator).
pub const MAX_WRITERS: usize = 4;
/// Subscribers per robot service (the reader plus loggers and tools).
pub const MAX_READERS: usize = 4;

impl RobotLink {
    /// Joins robot `robot` in domain `domain` as node `node_name`.
    pub fn open(domain: &RunId, robot: &str, node_name: &str) -> Result<Self, RobotIoError> {
        if robot.is_empty() || !robot.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
            return Err(
                TransportError::Name { name: robot.to_owned(), reason: "a robot name is 1+ characters from [A-Za-z0-9_-]".into() }.into()
            );
        }
        Ok(Self { transport: Transport::open(domain, node_name)?, robot: robot.to_owned() })
    }

    /// The robot's name.
    #[must_use]
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// True once SIGINT or SIGTERM has been received.
    #[must_use]
    pub fn termination_requested(&self) -> bool {
        self.transport.termination_requested()
    }

    fn service_name(&self, service: &str) -> Result<ServiceName, TransportError> {
        let name = format!("robot/{}/{service}", self.robot);
        ServiceName::new(&name).map_err(|e| TransportError::Name { name, reason: format!("{e:?}") })
    }

    fn ports<M: RobotMessage>(&self) -> Result<(PubSubPorts<M>, EventPorts), RobotIoError> {
        let node = self.transport.node();
        let name = self.service_name(M::SERVICE)?;
        let pubsub = node
            .service_builder(&name)
            .publish_subscribe::<M>()
            .max_publishers(MAX_WRITERS)
            .max_subscribers(MAX_READERS)
            .max_nodes(MAX_WRITERS + MAX_READERS + 2)
            .history_size(1)
            .subscriber_max_buffer_size(8)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| open_error::<M>(&self.transport, &self.robot, &name, &format!("{e:?}")))?;
        let event = node
            .service_builder(&name)
            .event()
            .max_notifiers(MAX_WRITERS)
            .max_listeners(MAX_READERS)
            .max_nodes(MAX_WRITERS + MAX_READERS + 2)
            .open_or_create()
            .map_err(ice("open a robot event service"))?;
        Ok((pubsub, event))
    }

    /// A writer of `M`.
    pub fn publisher<M: RobotMessage>(&self) -> Result<RobotPublisher<M>, RobotIoError> {
        let (pubsub, event) = self.ports::<M>()?;
        let publisher = pubsub.publisher_builder().max_loaned_samples(1).create().map_err(ice("create a robot publisher"))?;
        let notifier = event.notifier_builder().create().map_err(ice("create a robot notifier"))?;
        Ok(RobotPublisher { publisher, notifier, seq: 0 })
    }

    /// A reader of `M`.
    pub fn subscriber<M: RobotMessage>(&self) -> Result<RobotSubscriber<M>, RobotIoError> {
        let (pubsub, event) = self.ports::<M>()?;
        let subscriber = pubsub.subscriber_builder().buffer_size(8).create().map_err(ice("create a robot subscriber"))?;
        let listener = event.listener_builder().create().map_err(ice("create a robot listener"))?;
        Ok(RobotSubscriber { subscriber, listener, robot: self.robot.clone(), next_seq: None, refused: 0, missed: 0, received: 0 })
    }
}

/// The error for a service that could not be opened: when the service exists with another
/// payload type, both layouts by name and size.
fn open_error<M: RobotMessage>(transport: &Transport, robot: &str, name: &ServiceName, detail: &str) -> RobotIoError {
    let ours = format!("{} ({} bytes, alignment {})", M::TYPE_NAME, std::mem::size_of::<M>(), std::mem::align_of::<M>());
    let mut theirs = None;
    let _ = ipc::Service::list(transport.config(), |s| {
        if s.static_details.name() == name {
            if let iceoryx2::service::static_config::messaging_pattern::MessagingPattern::PublishSubscribe(p) =
                s.static_details.messaging_pattern()
            {
                let t = &p.message_type_details().payload;
                theirs = Some(format!("{} ({} bytes, alignment {})", t.type_name(), t.size(), t.alignment()));
            }
        }
        CallbackProgression::Continue
    });
    match theirs {
        Some(theirs) if theirs != ours => RobotIoError::Layout { robot: robot.to_owned(), service: M::SERVICE, ours, theirs },
        _ => TransportError::Iceoryx { op: "open a robot service", detail: detail.to_owned() }.into(),
    }
}

/// Writes messages of one kind and wakes the readers.
pub struct RobotPublisher<M: RobotMessage> {
    publisher: Publisher<ipc::Service, M, ()>,
    notifier: Notifier<ipc::Service>,
    seq: u64,
}

impl<M: RobotMessage> std::fmt::Debug for RobotPublisher<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotPublisher").field("service", &M::SERVICE).field("seq", &self.seq).finish_non_exhaustive()
    }
}

impl<M: RobotMessage> RobotPublisher<M> {
    /// Stamps `m` (version, size, the next sequence number, now), sends it and wakes the
    /// readers. Returns the header as sent.
    pub fn send(&mut self, mut m: M) -> Result<MsgHeader, TransportError> {
        self.send_as_version(&mut m, ROBOT_INTERFACE_VERSION)
    }

    /// [`Self::send`] with another version in the header (tests of the refusal).
    pub fn send_as_version(&mut self, m: &mut M, version: u32) -> Result<MsgHeader, TransportError> {
        *m.header_mut() = MsgHeader { version, size: std::mem::size_of::<M>() as u32, seq: self.seq, stamp_ns: monotonic_ns() };
        self.seq += 1;
        self.publisher.send_copy(*m).map_err(ice("send a robot message"))?;
        self.notifier.notify().map_err(ice("notify a robot message"))?;
        Ok(*m.header())
    }

    /// Sends `m` as a relay does (`robot-faults`): the writer's version, size and time stamp
    /// kept as they are, only the sequence number this publisher's own, so that the reader's
    /// missed count is the relay hop's losses alone. Returns the header as sent.
    pub fn relay(&mut self, mut m: M) -> Result<MsgHeader, TransportError> {
        m.header_mut().seq = self.seq;
        self.seq += 1;
        self.publisher.send_copy(m).map_err(ice("relay a robot message"))?;
        self.notifier.notify().map_err(ice("notify a robot message"))?;
        Ok(*m.header())
    }
}

/// Reads messages of one kind; refuses (and counts) other versions, counts missed ones.
pub struct RobotSubscriber<M: RobotMessage> {
    subscriber: Subscriber<ipc::Service, M, ()>,
    listener: Listener<ipc::Service>,
    robot: String,
    next_seq: Option<u64>,
    refused: u64,
    missed: u64,
    received: u64,
}

impl<M: RobotMessage> std::fmt::Debug for RobotSubscriber<M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotSubscriber").field("service", &M::SERVICE).field("received", &self.received).finish_non_exhaustive()
    }
}

impl<M: RobotMessage> RobotSubscriber<M> {
    /// Messages refused for their version or size.
    #[must_use]
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Messages never seen (sequence gaps: overwritten in the buffer, or lost by the writer).
    #[must_use]
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// Messages accepted.
    #[must_use]
    pub fn received(&self) -> u64 {
        self.received
    }

    /// Every message queued since the last call, oldest first, into `out`. A message of another
    /// version is refused, counted, and reported as the error after the rest were taken.
    pub fn drain_into(&mut self, out: &mut Vec<M>) -> Result<(), RobotIoError> {
        self.listener.try_wait(|_| {}).map_err(ice("drain robot events"))?;
        let mut refused = None;
        while let Some(sample) = self.subscriber.receive().map_err(ice("receive a robot message"))? {
            let m = *sample.payload();
            let h = *m.header();
            if h.version != ROBOT_INTERFACE_VERSION || h.size as usize != std::mem::size_of::<M>() {
                self.refused += 1;
                refused = Some(RobotIoError::Version {
                    robot: self.robot.clone(),
                    service: M::SERVICE,
                    got: h.version,
                    size: h.size,
                    expected_size: std::mem::size_of::<M>() as u32,
                });
                continue;
            }
            if let Some(next) = self.next_seq {
                if h.seq > next {
                    self.missed += h.seq - next;
                }
            }
            // A restarted writer counts from 0 again; follow it.
            self.next_seq = Some(h.seq + 1);
            self.received += 1;
            out.push(m);
        }
        refused.map_or(Ok(()), Err)
    }

    /// The newest message queued since the last call, if any.
    pub fn latest(&mut self) -> Result<Option<M>, RobotIoError> {
        let mut all = Vec::new();
        let r = self.drain_into(&mut all);
        match (r, all.pop()) {
            (_, Some(m)) => Ok(Some(m)),
            (Err(e), None) => Err(e),
            (Ok(()), None) => Ok(None),
        }
    }

    /// Blocks (in the kernel) until a message may have arrived or `deadline` passes. Returns
    /// false at the deadline.
    pub fn wait_until(&self, deadline: Instant) -> Result<bool, TransportError> {
        if self.subscriber.has_samples().map_err(ice("poll a robot subscriber"))? {
            return Ok(true);
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left < crate::transport::MIN_LISTENER_WAIT {
            return Ok(false);
        }
        match self.listener.timed_wait(|_| {}, left) {
            // A signal (Ctrl-C) ends the wait early; the caller checks for termination.
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {}
            Err(e) => return Err(ice("wait on a robot service")(e)),
        }
        self.subscriber.has_samples().map_err(ice("poll a robot subscriber"))
    }

    /// Waits up to `timeout` for a message.
    pub fn wait(&self, timeout: Duration) -> Result<bool, TransportError> {
        self.wait_until(Instant::now() + timeout)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn domain() -> RunId {
        RunId::unique("robot-io-test")
    }

    #[test]
    fn messages_go_through_and_other_versions_are_refused_and_counted() {
        let d = domain();
        let robot = RobotLink::open(&d, "t1", "robot").expect("robot");
        let ctl = RobotLink::open(&d, "t1", "deploy").expect("deploy");
        let mut state_pub = robot.publisher::<RobotState>().expect("pub");
        let mut state_sub = ctl.subscriber::<RobotState>().expect("sub");
        let mut s = RobotState::zeroed();
        s.n_joints = 14;
        s.q[3] = 0.25;
        let h = state_pub.send(s).expect("send");
        assert!(state_sub.wait(Duration::from_secs(5)).expect("wait"));
        let got = state_sub.latest().expect("latest").expect("a state");
        assert_eq!((got.n_joints, got.q[3], got.header), (14, 0.25, h));
        state_pub.send_as_version(&mut s, 99).expect("send v99");
        let e = state_sub.latest().expect_err("refused");
        let text = e.to_string();
        assert!(text.contains("version 99") && text.contains(&format!("version {ROBOT_INTERFACE_VERSION}")), "{text}");
        assert_eq!((state_sub.refused(), state_sub.received()), (1, 1));
        // The sequence number jumped over the refused message: counted as missed once the next
        // valid one comes.
        state_pub.send(s).expect("send");
        assert!(state_sub.latest().expect("latest").is_some());
        assert_eq!(state_sub.missed(), 1);
        drop((state_pub, state_sub, robot, ctl));
        assert!(d.leftover_files().is_empty(), "{:?}", d.leftover_files());
    }

    #[test]
    fn a_reader_waits_in_the_kernel_and_times_out() {
        let d = domain();
        let ctl = RobotLink::open(&d, "t1", "deploy").expect("deploy");
        let sub = ctl.subscriber::<JointTargets>().expect("sub");
        let t0 = Instant::now();
        assert!(!sub.wait(Duration::from_millis(30)).expect("wait"));
        assert!(t0.elapsed() >= Duration::from_millis(30));
    }

    /// A deadline under a microsecond away returns at once: iceoryx2 would read it as a zero
    /// socket timeout, which blocks until the next event ([`crate::transport::MIN_LISTENER_WAIT`]).
    /// The wait runs on a thread so that a regression fails (after a minute) instead of hanging.
    #[test]
    fn a_wait_shorter_than_a_microsecond_does_not_block() {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let d = domain();
            let ctl = RobotLink::open(&d, "t1", "deploy").expect("deploy");
            let sub = ctl.subscriber::<JointTargets>().expect("sub");
            let got = [1, 500, 999].map(|ns| sub.wait(Duration::from_nanos(ns)).expect("wait"));
            tx.send(got).expect("send");
        });
        let got = rx.recv_timeout(Duration::from_secs(60)).expect("sub-microsecond waits returned");
        assert_eq!(got, [false; 3]);
    }

    /// A state of another (older) layout under the same type name, as a stale client would have.
    #[derive(Debug, Clone, Copy, ZeroCopySend)]
    #[repr(C)]
    #[type_name("dribble::robot::RobotState")]
    struct OldState {
        header: MsgHeader,
        q: [f32; 12],
    }
    impl RobotMessage for OldState {
        const SERVICE: &'static str = "state";
        const TYPE_NAME: &'static str = "dribble::robot::RobotState";
        fn zeroed() -> Self {
            Self { header: MsgHeader::default(), q: [0.0; 12] }
        }
        fn header(&self) -> &MsgHeader {
            &self.header
        }
        fn header_mut(&mut self) -> &mut MsgHeader {
            &mut self.header
        }
    }

    #[test]
    fn a_service_of_another_layout_is_refused_naming_both() {
        let d = domain();
        let old = RobotLink::open(&d, "t1", "old-robot").expect("old");
        let _p = old.publisher::<OldState>().expect("old publisher");
        let ctl = RobotLink::open(&d, "t1", "deploy").expect("deploy");
        let e = ctl.subscriber::<RobotState>().expect_err("layout");
        let text = e.to_string();
        assert!(text.contains("72 bytes") && text.contains("456 bytes") && text.contains("robot/t1/state"), "{text}");
    }

    #[test]
    fn bad_robot_names_are_refused_by_name() {
        let e = RobotLink::open(&domain(), "t1/x", "n").expect_err("slash");
        assert!(e.to_string().contains("t1/x"), "{e}");
    }

    #[test]
    fn the_layouts_have_no_implicit_padding() {
        // Field offsets as docs/ROBOT_INTERFACE.md gives them.
        assert_eq!(std::mem::offset_of!(RobotState, q), 32);
        assert_eq!(std::mem::offset_of!(RobotState, imu_quat_xyzw), 32 + 3 * 4 * MAX_JOINTS);
        assert_eq!(std::mem::offset_of!(BallDetection, capture_ns), 56);
        assert_eq!(std::mem::offset_of!(JointTargets, q), 48);
        assert_eq!(std::mem::offset_of!(OperatorCommand, buttons), 32);
        assert_eq!(std::mem::align_of::<RobotState>(), 8);
    }
}
