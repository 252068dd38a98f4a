//! The zero-copy transport: rollouts (many workers → one learner) and weights (one learner → many
//! workers) as iceoryx2 publish-subscribe services with `[f32]` slices, each paired with an event
//! service so that receivers block instead of polling.
//!
//! Writers fill the loaned shared-memory sample in place (no intermediate buffer, no
//! serialization); readers get a view of the same memory. Every received sample's wire version,
//! layout hash and length are checked, and a mismatch is refused with an error and counted.

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use iceoryx2::sample_mut::SampleMut;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// The shortest wait handed to an iceoryx2 listener; a shorter one is no wait. iceoryx2 0.10
/// sets a listener's timeout as its socket's `SO_RCVTIMEO` in whole microseconds, and a zero
/// `timeval` there means no timeout at all: a wait of under 1 µs — a deadline a few hundred
/// nanoseconds away — would block until the next event, which may never come (seen as a hung
/// robot-side loop once its peer went quiet).
pub const MIN_LISTENER_WAIT: Duration = Duration::from_micros(10);

use crate::error::TransportError;
use crate::run::RunId;
use crate::wire::{payload_checksum, RolloutHeader, WeightsHeader, ROLLOUT_FLAG_ACK_REQUEST, WIRE_VERSION};

/// Name of the rollout service inside a run.
pub const ROLLOUTS: &str = "rollouts";
/// Name of the event service on which the learner acknowledges handshake chunks.
pub const ROLLOUT_ACKS: &str = "rollouts-ack";
/// Name of the weights service inside a run.
pub const WEIGHTS: &str = "weights";

/// Largest event id on the run's event services; worker ids must not exceed it.
pub const MAX_EVENT_ID: usize = 1023;

fn ice<E: std::fmt::Debug>(op: &'static str) -> impl FnOnce(E) -> TransportError {
    move |e| TransportError::Iceoryx { op, detail: format!("{e:?}") }
}

/// A listener's wait: `Ok(true)` when a signal interrupted it. iceoryx2 reports SIGINT and
/// SIGTERM as an error of the wait; that is a stop request (latched in `crate::signals`, which
/// the caller's loop reads), never a failure.
fn interrupted<T>(r: Result<T, iceoryx2::port::listener::ListenerWaitError>, op: &'static str) -> Result<bool, TransportError> {
    match r {
        Ok(_) => Ok(false),
        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(true),
        Err(e) => Err(ice(op)(e)),
    }
}

/// What a rollout publisher does when the learner's buffer is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backpressure {
    /// Wait until the learner has room: no chunk is ever lost (the default).
    #[default]
    Block,
    /// Drop the chunk and count it in [`RolloutPublisher::dropped`].
    DropAndCount,
}

/// Settings of the rollout service. Every process of a run must use the same values for the
/// service-level fields (the first process fixes them).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RolloutSpec {
    /// Largest number of publishers (worker processes) at once. Default 64.
    pub max_publishers: usize,
    /// Length of one chunk's payload in `f32`.
    pub chunk_len: usize,
    /// Layout hash every chunk must carry.
    pub layout_hash: u64,
    /// Chunks the learner can queue per publisher before publishers block. Default 4.
    pub subscriber_buffer: usize,
    /// Chunks the learner may hold at once (e.g. a whole batch built over samples). Default 4.
    pub max_borrowed: usize,
}

impl RolloutSpec {
    /// A spec with the default limits for chunks of `chunk_len` floats.
    #[must_use]
    pub fn new(chunk_len: usize, layout_hash: u64) -> Self {
        Self { max_publishers: 64, chunk_len, layout_hash, subscriber_buffer: 4, max_borrowed: 4 }
    }

    fn validate(&self) -> Result<(), TransportError> {
        let bad = |field, value: usize, allowed| Err(TransportError::Spec { field, value: value.to_string(), allowed });
        if self.chunk_len == 0 {
            return bad("rollout.chunk_len", self.chunk_len, "at least 1 float");
        }
        if !(1..=1024).contains(&self.max_publishers) {
            return bad("rollout.max_publishers", self.max_publishers, "1 to 1024");
        }
        if !(1..=1024).contains(&self.subscriber_buffer) {
            return bad("rollout.subscriber_buffer", self.subscriber_buffer, "1 to 1024");
        }
        if !(1..=1024).contains(&self.max_borrowed) {
            return bad("rollout.max_borrowed", self.max_borrowed, "1 to 1024");
        }
        Ok(())
    }
}

/// Settings of the weights service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WeightsSpec {
    /// Number of `f32` parameters.
    pub len: usize,
    /// Layout hash of the parameter vector.
    pub layout_hash: u64,
    /// Largest number of subscribers (workers, deploy, tools). Default 16. Each adds three
    /// weight-sized samples to the publisher's shared memory.
    pub max_subscribers: usize,
}

impl WeightsSpec {
    /// A spec with the default limits.
    #[must_use]
    pub fn new(len: usize, layout_hash: u64) -> Self {
        Self { len, layout_hash, max_subscribers: 16 }
    }

    fn validate(&self) -> Result<(), TransportError> {
        if self.len == 0 {
            return Err(TransportError::Spec { field: "weights.len", value: self.len.to_string(), allowed: "at least 1 float" });
        }
        if !(1..=1024).contains(&self.max_subscribers) {
            return Err(TransportError::Spec {
                field: "weights.max_subscribers",
                value: self.max_subscribers.to_string(),
                allowed: "1 to 1024",
            });
        }
        Ok(())
    }
}

/// One process's attachment to a run: an iceoryx2 node with the run's isolated config.
pub struct Transport {
    node: std::mem::ManuallyDrop<Node<ipc::Service>>,
    run: RunId,
    config: Config,
}

impl std::fmt::Debug for Transport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Transport").field("run", &self.run).finish_non_exhaustive()
    }
}

impl Drop for Transport {
    fn drop(&mut self) {
        // SAFETY: the node is dropped exactly once, here, and never used afterwards.
        unsafe { std::mem::ManuallyDrop::drop(&mut self.node) };
        // The run's global management segment outlives its nodes; the last one out removes it so
        // that a clean exit leaves no file of the run behind.
        let mut nodes = 0usize;
        let listed = Node::<ipc::Service>::list(&self.config, |_| {
            nodes += 1;
            CallbackProgression::Continue
        });
        if listed.is_ok() && nodes == 0 {
            // SAFETY: no node of this run's domain exists any more (just listed), so no process
            // is using the segment; a node created concurrently re-creates it.
            let _ = unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(&self.config) };
        }
    }
}

impl Transport {
    /// Joins run `run` as node `node_name`. Removes the resources of dead nodes of the same run
    /// first (a crashed predecessor), so a restarted process can take its slot. SIGINT and
    /// SIGTERM are caught by the node and reported by [`Transport::termination_requested`].
    pub fn open(run: &RunId, node_name: &str) -> Result<Self, TransportError> {
        crate::signals::install();
        let config = run.iceoryx_config()?;
        let name = NodeName::new(node_name).map_err(|e| TransportError::Name { name: node_name.to_owned(), reason: format!("{e:?}") })?;
        let node = NodeBuilder::new().name(&name).config(&config).create::<ipc::Service>().map_err(ice("create node"))?;
        let cleaned = node.try_cleanup_dead_nodes();
        if cleaned.cleanups > 0 || cleaned.failed_cleanups > 0 {
            tracing::info!(
                run = %run, removed = cleaned.cleanups, failed = cleaned.failed_cleanups,
                "removed resources of dead nodes"
            );
        }
        Ok(Self { node: std::mem::ManuallyDrop::new(node), run: run.clone(), config })
    }

    /// The run this transport belongs to.
    #[must_use]
    pub fn run(&self) -> &RunId {
        &self.run
    }

    /// The underlying node, for WaitSets and extra services.
    #[must_use]
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// The run's iceoryx2 config.
    #[must_use]
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// True once SIGINT or SIGTERM has been received by this process.
    #[must_use]
    pub fn termination_requested(&self) -> bool {
        crate::signals::termination_requested()
    }

    /// Creates a port; if that fails, removes dead nodes (a killed predecessor may still hold the
    /// slot) and tries once more.
    fn create_reclaiming<T, E: std::fmt::Debug>(&self, op: &'static str, create: impl Fn() -> Result<T, E>) -> Result<T, TransportError> {
        create().or_else(|_| {
            self.node.blocking_cleanup_dead_nodes(Duration::from_secs(1));
            create().map_err(ice(op))
        })
    }

    fn rollout_service(&self, spec: &RolloutSpec) -> Result<PubSubFactory<ipc::Service, [f32], RolloutHeader>, TransportError> {
        spec.validate()?;
        self.node
            .service_builder(&self.run.service_name(ROLLOUTS)?)
            .publish_subscribe::<[f32]>()
            .user_header::<RolloutHeader>()
            .max_publishers(spec.max_publishers)
            .max_subscribers(1)
            .max_nodes(spec.max_publishers + 4)
            .subscriber_max_buffer_size(spec.subscriber_buffer)
            .subscriber_max_borrowed_samples(spec.max_borrowed)
            .history_size(0)
            .enable_safe_overflow(false)
            .open_or_create()
            .map_err(ice("open the rollout service"))
    }

    fn event_service(
        &self,
        service: &str,
        max_notifiers: usize,
        max_listeners: usize,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, TransportError> {
        self.node
            .service_builder(&self.run.service_name(service)?)
            .event()
            .event_id_max_value(MAX_EVENT_ID)
            .max_notifiers(max_notifiers)
            .max_listeners(max_listeners)
            .max_nodes(max_notifiers + max_listeners + 4)
            .open_or_create()
            .map_err(ice("open an event service"))
    }

    /// A rollout publisher for worker `worker_id`.
    pub fn rollout_publisher(
        &self,
        spec: &RolloutSpec,
        worker_id: u32,
        backpressure: Backpressure,
    ) -> Result<RolloutPublisher, TransportError> {
        if worker_id as usize > MAX_EVENT_ID {
            return Err(TransportError::Spec { field: "worker_id", value: worker_id.to_string(), allowed: "0 to 1023" });
        }
        let service = self.rollout_service(spec)?;
        let strategy = match backpressure {
            Backpressure::Block => BackpressureStrategy::RetryUntilDelivered,
            Backpressure::DropAndCount => BackpressureStrategy::DiscardData,
        };
        let create = || {
            service
                .publisher_builder()
                .initial_max_slice_len(spec.chunk_len)
                .allocation_strategy(AllocationStrategy::Static)
                .max_loaned_samples(1)
                .backpressure_strategy(strategy)
                // A blocked send gives up its chunk (counted as undelivered) once SIGINT/SIGTERM
                // arrives, so a full, stalled learner queue cannot keep a worker from exiting.
                .set_backpressure_handler(|info: &iceoryx2::port::BackpressureInfo| {
                    if crate::signals::termination_requested() {
                        iceoryx2::port::BackpressureAction::DiscardData
                    } else {
                        // Spin briefly (a slot usually frees within microseconds), then sleep
                        // between retries: a long wait (the learner's PPO update, a gateway's
                        // link) must not take a core from the process it waits for.
                        if info.retries > 64 {
                            std::thread::sleep(Duration::from_micros(100));
                        }
                        iceoryx2::port::BackpressureAction::Retry
                    }
                })
                .create()
        };
        let publisher = self.create_reclaiming("create a rollout publisher", create)?;
        let notifier =
            self.event_service(ROLLOUTS, spec.max_publishers, 1)?.notifier_builder().create().map_err(ice("create a rollout notifier"))?;
        let acks = self
            .event_service(ROLLOUT_ACKS, 1, spec.max_publishers)?
            .listener_builder()
            .create()
            .map_err(ice("create a rollout ack listener"))?;
        Ok(RolloutPublisher {
            service,
            publisher,
            notifier,
            acks,
            handshake_pending: backpressure == Backpressure::Block,
            worker_id,
            seq: 0,
            spec: spec.clone(),
            backpressure,
            dropped: 0,
            subscriber_wait: Duration::from_secs(60),
        })
    }

    /// The learner's rollout subscriber.
    pub fn rollout_subscriber(&self, spec: &RolloutSpec) -> Result<RolloutSubscriber, TransportError> {
        let service = self.rollout_service(spec)?;
        let create = || service.subscriber_builder().buffer_size(spec.subscriber_buffer).create();
        let subscriber = self.create_reclaiming("create the rollout subscriber", create)?;
        let listener = self
            .event_service(ROLLOUTS, spec.max_publishers, 1)?
            .listener_builder()
            .create()
            .map_err(ice("create the rollout listener"))?;
        let acks = self
            .event_service(ROLLOUT_ACKS, 1, spec.max_publishers)?
            .notifier_builder()
            .create()
            .map_err(ice("create the rollout ack notifier"))?;
        Ok(RolloutSubscriber {
            subscriber,
            listener,
            acks,
            spec: spec.clone(),
            refused: 0,
            next_seq: std::collections::HashMap::new(),
            gaps: 0,
        })
    }

    fn weights_service(&self, spec: &WeightsSpec) -> Result<PubSubFactory<ipc::Service, [f32], WeightsHeader>, TransportError> {
        spec.validate()?;
        self.node
            .service_builder(&self.run.service_name(WEIGHTS)?)
            .publish_subscribe::<[f32]>()
            .user_header::<WeightsHeader>()
            .max_publishers(1)
            .max_subscribers(spec.max_subscribers)
            .max_nodes(spec.max_subscribers + 4)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(2)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(ice("open the weights service"))
    }

    /// The learner's weights publisher.
    pub fn weights_publisher(&self, spec: &WeightsSpec) -> Result<WeightsPublisher, TransportError> {
        let service = self.weights_service(spec)?;
        let create = || {
            service
                .publisher_builder()
                .initial_max_slice_len(spec.len)
                .allocation_strategy(AllocationStrategy::Static)
                .max_loaned_samples(1)
                .create()
        };
        let publisher = self.create_reclaiming("create the weights publisher", create)?;
        let notifier = self
            .event_service(WEIGHTS, 1, spec.max_subscribers)?
            .notifier_builder()
            .create()
            .map_err(ice("create the weights notifier"))?;
        let epoch = (unix_ns() as u32) ^ std::process::id().rotate_left(16) | 1;
        Ok(WeightsPublisher { service, publisher, notifier, spec: spec.clone(), epoch, subscribers_seen: 0, task_stage: 1 })
    }

    /// A weights subscriber; it receives the newest weights at once if any were published.
    pub fn weights_subscriber(&self, spec: &WeightsSpec) -> Result<WeightsSubscriber, TransportError> {
        let service = self.weights_service(spec)?;
        let subscriber =
            service.subscriber_builder().buffer_size(1).history_request(1).create().map_err(ice("create a weights subscriber"))?;
        let listener =
            self.event_service(WEIGHTS, 1, spec.max_subscribers)?.listener_builder().create().map_err(ice("create a weights listener"))?;
        Ok(WeightsSubscriber { subscriber, listener, spec: spec.clone(), refused: 0, any_layout: false })
    }
}

/// Publishes rollout chunks of one worker.
pub struct RolloutPublisher {
    service: PubSubFactory<ipc::Service, [f32], RolloutHeader>,
    publisher: Publisher<ipc::Service, [f32], RolloutHeader>,
    notifier: Notifier<ipc::Service>,
    /// Acknowledgements of handshake chunks from the learner.
    acks: Listener<ipc::Service>,
    /// The next chunk is sent as a handshake and waits for its acknowledgement (Block mode).
    handshake_pending: bool,
    worker_id: u32,
    seq: u64,
    spec: RolloutSpec,
    backpressure: Backpressure,
    dropped: u64,
    subscriber_wait: Duration,
}

/// A loaned rollout chunk in shared memory, to be filled in place and sent.
pub struct RolloutLoan<'a> {
    sample: SampleMut<ipc::Service, [f32], RolloutHeader>,
    owner: &'a mut RolloutPublisher,
}

impl RolloutPublisher {
    /// How long [`RolloutLoan::send`] waits for a subscriber in [`Backpressure::Block`] mode before
    /// giving up (default 60 s).
    pub fn set_subscriber_wait(&mut self, wait: Duration) {
        self.subscriber_wait = wait;
    }

    /// Chunks dropped so far ([`Backpressure::DropAndCount`], or no subscriber in drop mode).
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Sequence number the next chunk will carry.
    #[must_use]
    pub fn next_seq(&self) -> u64 {
        self.seq
    }

    /// Number of subscribers connected to the rollout service now.
    #[must_use]
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Loans one chunk of `spec.chunk_len` floats in shared memory.
    pub fn loan(&mut self) -> Result<RolloutLoan<'_>, TransportError> {
        let uninit = self.publisher.loan_slice_uninit(self.spec.chunk_len).map_err(ice("loan a rollout chunk"))?;
        // SAFETY: `f32` has no invalid bit patterns and the loaned memory is a mapped shared-memory
        // segment whose every byte was initialised by the kernel (zero-fill) or by an earlier
        // sample; skipping a zero-fill saves one full write pass over the chunk. Writers overwrite
        // the whole payload before sending.
        let sample = unsafe { uninit.assume_init() };
        Ok(RolloutLoan { sample, owner: self })
    }
}

impl RolloutLoan<'_> {
    /// The header; the transport sets `wire_version`, `worker_id`, `layout_hash`, `seq` and
    /// `payload_len` at send, the writer sets the rest.
    pub fn header_mut(&mut self) -> &mut RolloutHeader {
        self.sample.user_header_mut()
    }

    /// The payload, in shared memory.
    pub fn payload_mut(&mut self) -> &mut [f32] {
        self.sample.payload_mut()
    }

    /// Fills `checksum` from the current payload (optional; costs one read pass).
    pub fn seal_checksum(&mut self) {
        let c = payload_checksum(self.sample.payload());
        self.sample.user_header_mut().checksum = c;
    }

    /// Sends the chunk and wakes the learner. Returns whether the chunk was delivered; in
    /// [`Backpressure::Block`] mode it waits (up to the subscriber wait) for a subscriber first,
    /// so a chunk is never lost for want of one.
    pub fn send(self) -> Result<bool, TransportError> {
        self.send_as_wire_version(WIRE_VERSION)
    }

    /// Sends with another wire version in the header: only for tests of the refusal path.
    #[doc(hidden)]
    pub fn send_as_wire_version(mut self, wire_version: u32) -> Result<bool, TransportError> {
        let owner = self.owner;
        {
            let h = self.sample.user_header_mut();
            h.wire_version = wire_version;
            h.worker_id = owner.worker_id;
            h.layout_hash = owner.spec.layout_hash;
            h.seq = owner.seq;
            h.payload_len = owner.spec.chunk_len as u64;
        }
        let handshake = owner.handshake_pending;
        if handshake {
            self.sample.user_header_mut().flags |= ROLLOUT_FLAG_ACK_REQUEST;
        }
        if owner.backpressure == Backpressure::Block {
            let start = Instant::now();
            while owner.subscribers() == 0 {
                if crate::signals::termination_requested() {
                    return Err(TransportError::Terminated);
                }
                if start.elapsed() > owner.subscriber_wait {
                    return Err(TransportError::NoSubscriber { service: ROLLOUTS, waited: start.elapsed() });
                }
                std::thread::sleep(Duration::from_millis(2));
            }
            owner.publisher.update_connections().map_err(ice("connect to the learner"))?;
        }
        let delivered = self.sample.send().map_err(ice("send a rollout chunk"))?;
        owner.seq += 1;
        if delivered == 0 {
            owner.dropped += 1;
            // The learner is gone or new: shake hands again before relying on blocking sends.
            owner.handshake_pending = owner.backpressure == Backpressure::Block;
            return Ok(false);
        }
        owner.notifier.notify().map_err(ice("notify the learner"))?;
        if handshake {
            owner.await_ack()?;
        }
        Ok(true)
    }
}

impl RolloutPublisher {
    /// Waits until the learner acknowledges the handshake chunk just sent. Until a subscriber has
    /// connected its end, a full queue drops chunks instead of blocking; after the acknowledgement
    /// the connection is established and `RetryUntilDelivered` holds.
    fn await_ack(&mut self) -> Result<(), TransportError> {
        let start = Instant::now();
        let me = self.worker_id as usize;
        loop {
            let mut acked = false;
            interrupted(
                self.acks.timed_wait(|e| acked |= e.id.as_value() == me, Duration::from_millis(10)),
                "wait for the learner's acknowledgement",
            )?;
            if acked {
                self.handshake_pending = false;
                return Ok(());
            }
            if crate::signals::termination_requested() {
                return Err(TransportError::Terminated);
            }
            if start.elapsed() > self.subscriber_wait {
                return Err(TransportError::NoSubscriber { service: ROLLOUTS, waited: start.elapsed() });
            }
        }
    }
}

/// A validated rollout chunk, a view of the publisher's shared memory (returned when dropped).
pub struct RolloutSample {
    sample: Sample<ipc::Service, [f32], RolloutHeader>,
}

impl RolloutSample {
    /// The header.
    #[must_use]
    pub fn header(&self) -> &RolloutHeader {
        self.sample.user_header()
    }

    /// The payload, in shared memory.
    #[must_use]
    pub fn payload(&self) -> &[f32] {
        self.sample.payload()
    }
}

/// The learner's end of the rollout service.
pub struct RolloutSubscriber {
    subscriber: Subscriber<ipc::Service, [f32], RolloutHeader>,
    listener: Listener<ipc::Service>,
    acks: Notifier<ipc::Service>,
    spec: RolloutSpec,
    refused: u64,
    next_seq: std::collections::HashMap<u32, u64>,
    gaps: u64,
}

impl RolloutSubscriber {
    /// Samples refused so far (wire version, layout, length or checksum mismatch).
    #[must_use]
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Chunks missing from the per-worker sequences so far (a restarted worker starts at 0
    /// again, which is not counted as a gap).
    #[must_use]
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// The listener, to attach to a WaitSet next to other wake sources.
    #[must_use]
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Takes the next chunk if one is queued; refuses (and counts) a mismatched one.
    pub fn try_receive(&mut self) -> Result<Option<RolloutSample>, TransportError> {
        // Consume pending wake-ups: every chunk comes with one, and undrained ones fill the
        // event socket until the publishers' `notify` blocks.
        self.listener.try_wait(|_| {}).map_err(ice("drain rollout events"))?;
        let Some(sample) = self.subscriber.receive().map_err(ice("receive a rollout chunk"))? else {
            return Ok(None);
        };
        let h = *sample.user_header();
        // The handshake is about the connection, not the content: acknowledge it even when the
        // chunk itself is refused below, so the sender learns the learner is listening.
        if h.flags & ROLLOUT_FLAG_ACK_REQUEST != 0 && (h.worker_id as usize) <= MAX_EVENT_ID {
            self.acks.notify_with_custom_event_id(EventId::new(h.worker_id as usize)).map_err(ice("acknowledge a handshake chunk"))?;
        }
        if let Err(e) = check_rollout(&h, sample.payload(), &self.spec) {
            self.refused += 1;
            return Err(e);
        }
        let expected = self.next_seq.entry(h.worker_id).or_insert(0);
        if h.seq > *expected {
            self.gaps += h.seq - *expected;
        }
        *expected = h.seq + 1;
        Ok(Some(RolloutSample { sample }))
    }

    /// Waits up to `timeout` for a chunk and takes it. Blocks in the kernel (no spinning);
    /// returns `Ok(None)` on timeout.
    pub fn receive_timeout(&mut self, timeout: Duration) -> Result<Option<RolloutSample>, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.try_receive()? {
                return Ok(Some(s));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left < MIN_LISTENER_WAIT {
                return Ok(None);
            }
            if interrupted(self.listener.timed_wait(|_| {}, left), "wait for rollouts")? {
                return Ok(None);
            }
        }
    }
}

/// What a rollout chunk must be to be read (`RolloutSubscriber::try_receive`): of this wire
/// version and layout, `spec.chunk_len` floats as its header says, its checksum (when set) its
/// payload's, collected in stage 1 or 2 (0: unset). Pure, for the fuzz tests (`core/tests/fuzz_wire.rs`).
pub fn check_rollout(h: &RolloutHeader, payload: &[f32], spec: &RolloutSpec) -> Result<(), TransportError> {
    if h.wire_version != WIRE_VERSION {
        return Err(TransportError::WireVersion { service: ROLLOUTS, expected: WIRE_VERSION, got: h.wire_version });
    }
    if h.layout_hash != spec.layout_hash {
        return Err(TransportError::LayoutHash { service: ROLLOUTS, expected: spec.layout_hash, got: h.layout_hash });
    }
    let n = payload.len();
    if n != spec.chunk_len || h.payload_len != n as u64 {
        return Err(TransportError::Length { service: ROLLOUTS, expected: spec.chunk_len, got: n });
    }
    if h.checksum != 0 {
        let c = payload_checksum(payload);
        if c != h.checksum {
            return Err(TransportError::Checksum { service: ROLLOUTS, expected: c, got: h.checksum });
        }
    }
    if h.task_stage > 2 {
        return Err(TransportError::Stage { service: ROLLOUTS, got: h.task_stage });
    }
    Ok(())
}

/// What a weights sample must be to be read (`WeightsSubscriber::latest`): of this wire
/// version, of this layout and `spec.len` floats (unless `any_layout`: a gateway forwarding
/// what it does not interpret), as long as its header says, for stage 1 or 2 (0: unset).
pub fn check_weights(h: &WeightsHeader, payload: &[f32], spec: &WeightsSpec, any_layout: bool) -> Result<(), TransportError> {
    if h.wire_version != WIRE_VERSION {
        return Err(TransportError::WireVersion { service: WEIGHTS, expected: WIRE_VERSION, got: h.wire_version });
    }
    if h.layout_hash != spec.layout_hash && !any_layout {
        return Err(TransportError::LayoutHash { service: WEIGHTS, expected: spec.layout_hash, got: h.layout_hash });
    }
    let n = payload.len();
    if (n != spec.len && !any_layout) || h.payload_len != n as u64 {
        return Err(TransportError::Length { service: WEIGHTS, expected: spec.len, got: n });
    }
    if h.task_stage > 2 {
        return Err(TransportError::Stage { service: WEIGHTS, got: h.task_stage });
    }
    Ok(())
}

/// Publishes the learner's weights.
pub struct WeightsPublisher {
    service: PubSubFactory<ipc::Service, [f32], WeightsHeader>,
    publisher: Publisher<ipc::Service, [f32], WeightsHeader>,
    notifier: Notifier<ipc::Service>,
    spec: WeightsSpec,
    epoch: u32,
    subscribers_seen: usize,
    task_stage: u32,
}

impl WeightsPublisher {
    /// The curriculum stage written into every broadcast from now on (1 at the start).
    pub fn set_task_stage(&mut self, stage: u32) {
        self.task_stage = stage;
    }

    /// Connects newly arrived subscribers and hands them the newest weights (history). Call it
    /// regularly while idle: iceoryx2 runs no background thread, so a late joiner is served here
    /// or at the next publication.
    pub fn update_connections(&mut self) -> Result<(), TransportError> {
        self.publisher.update_connections().map_err(ice("update weight subscribers"))?;
        // History reaches a new subscriber silently: wake it so it takes the weights at once
        // instead of at its next timeout.
        let now = self.service.dynamic_config().number_of_subscribers();
        if now > self.subscribers_seen {
            self.notifier.notify().map_err(ice("notify new weight subscribers"))?;
        }
        self.subscribers_seen = now;
        Ok(())
    }

    /// Publishes weights of version `policy_version`, written in place by `fill` into the
    /// shared-memory sample. Returns the number of subscribers reached.
    pub fn publish(&mut self, policy_version: u64, fill: impl FnOnce(&mut [f32])) -> Result<usize, TransportError> {
        let uninit = self.publisher.loan_slice_uninit(self.spec.len).map_err(ice("loan a weights sample"))?;
        // SAFETY: as in `RolloutPublisher::loan`: plain f32 over initialised shared memory.
        let mut sample = unsafe { uninit.assume_init() };
        fill(sample.payload_mut());
        *sample.user_header_mut() = WeightsHeader {
            wire_version: WIRE_VERSION,
            publisher_epoch: self.epoch,
            layout_hash: self.spec.layout_hash,
            policy_version,
            payload_len: self.spec.len as u64,
            published_unix_ns: unix_ns(),
            task_stage: self.task_stage,
            reserved: 0,
        };
        let n = sample.send().map_err(ice("send weights"))?;
        self.notifier.notify().map_err(ice("notify weight subscribers"))?;
        Ok(n)
    }

    /// Republishes weights that came from the learner on another host (`dribble-remote`): the
    /// learner's epoch, version, stage and publication time are kept, `fill` writes the
    /// parameters. Returns the number of subscribers reached.
    pub fn publish_forwarded(&mut self, from: &WeightsHeader, fill: impl FnOnce(&mut [f32])) -> Result<usize, TransportError> {
        let uninit = self.publisher.loan_slice_uninit(self.spec.len).map_err(ice("loan a weights sample"))?;
        // SAFETY: as in `RolloutPublisher::loan`: plain f32 over initialised shared memory.
        let mut sample = unsafe { uninit.assume_init() };
        fill(sample.payload_mut());
        *sample.user_header_mut() =
            WeightsHeader { wire_version: WIRE_VERSION, layout_hash: self.spec.layout_hash, payload_len: self.spec.len as u64, ..*from };
        let n = sample.send().map_err(ice("send weights"))?;
        self.notifier.notify().map_err(ice("notify weight subscribers"))?;
        Ok(n)
    }
}

/// Nanoseconds since the Unix epoch (0 if the clock is before it).
#[must_use]
pub fn unix_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// A validated weights sample, a view of shared memory.
pub struct WeightsSample {
    sample: Sample<ipc::Service, [f32], WeightsHeader>,
}

impl WeightsSample {
    /// The header.
    #[must_use]
    pub fn header(&self) -> &WeightsHeader {
        self.sample.user_header()
    }

    /// The flattened parameters.
    #[must_use]
    pub fn payload(&self) -> &[f32] {
        self.sample.payload()
    }
}

/// A worker's (or deploy's) end of the weights service.
pub struct WeightsSubscriber {
    subscriber: Subscriber<ipc::Service, [f32], WeightsHeader>,
    listener: Listener<ipc::Service>,
    spec: WeightsSpec,
    refused: u64,
    any_layout: bool,
}

impl WeightsSubscriber {
    /// Takes weights of any length and layout hash (still checking the wire version and that
    /// the header's length matches the payload): for a gateway that forwards weights it does
    /// not interpret.
    pub fn accept_any_layout(&mut self) {
        self.any_layout = true;
    }

    /// Samples refused so far.
    #[must_use]
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// The listener, to attach to a WaitSet.
    #[must_use]
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// The newest weights published since the last call, if any (older queued ones are skipped).
    pub fn latest(&mut self) -> Result<Option<WeightsSample>, TransportError> {
        // Consume pending wake-ups (see `RolloutSubscriber::try_receive`).
        self.listener.try_wait(|_| {}).map_err(ice("drain weight events"))?;
        let mut newest = None;
        while let Some(sample) = self.subscriber.receive().map_err(ice("receive weights"))? {
            if let Err(e) = check_weights(sample.user_header(), sample.payload(), &self.spec, self.any_layout) {
                self.refused += 1;
                return Err(e);
            }
            newest = Some(WeightsSample { sample });
        }
        Ok(newest)
    }

    /// Waits up to `timeout` for new weights; returns the newest or `None` on timeout.
    pub fn wait_latest(&mut self, timeout: Duration) -> Result<Option<WeightsSample>, TransportError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(s) = self.latest()? {
                return Ok(Some(s));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left < MIN_LISTENER_WAIT {
                return Ok(None);
            }
            if interrupted(self.listener.timed_wait(|_| {}, left), "wait for weights")? {
                return Ok(None);
            }
        }
    }
}
