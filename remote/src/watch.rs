//! What Zenoh says only in its log, turned into verdicts and counters.
//!
//! Zenoh hides why a link failed behind its retries: a host whose password or certificate the
//! learner refuses just never connects, and the ACL drops forbidden puts without a counter. A
//! tracing [`layer`] (installed by `broker`'s `main`, with its own filter, so the printed log is
//! unchanged) watches the few events that carry these facts:
//!
//! - on a worker host, Zenoh's "Unable to connect to configured peer … ! <why>. Retry in …":
//!   [`LinkFailure::classify`] tells an unreachable learner from a refused certificate, an
//!   untrusted learner certificate and a refused password; the host gateway gives up on
//!   refusals ([`take_link_failures`]);
//! - on the learner host, the TLS link accepted or refused (our `zenoh-link-tls` patch logs the
//!   peer's address and certificate name) and Zenoh's "Invalid password" / "Invalid user" of the
//!   open handshake ([`take_learner_refusals`], [`counts`]);
//! - the learner's ACL denials (Zenoh logs them at trace level only): [`counts`].

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::sync::Mutex;

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::filter::Targets;
use tracing_subscriber::layer::{Context, Layer};

/// Why a host's link to the learner failed, from Zenoh's own words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkFailure {
    /// No TCP/TLS link (connection refused, no route, timed out): the learner may not be up yet.
    Unreachable(String),
    /// The learner's TLS refused this host's certificate (a TLS alert came back): it is not
    /// signed by the run's CA, or it expired.
    CertificateRefused(String),
    /// This host does not trust the learner's certificate (its `ca.pem` is another run's).
    LearnerUntrusted(String),
    /// TLS held, then the learner closed the link at Zenoh's open handshake: its user/password
    /// check refused this host's `<host>.password`.
    PasswordRefused(String),
}

impl LinkFailure {
    /// Classifies the reason Zenoh gives for a failed connect.
    #[must_use]
    pub fn classify(reason: &str) -> Self {
        // Without Zenoh's source location ("… at vendor/zenoh-link-tls/src/unicast.rs:213.").
        let r = match reason.trim().rsplit_once(" at ") {
            Some((head, place)) if place.contains(".rs:") => head,
            _ => reason.trim(),
        };
        let r = r.to_owned();
        if r.contains("received fatal alert") {
            Self::CertificateRefused(r)
        } else if r.contains("invalid peer certificate") {
            Self::LearnerUntrusted(r)
        } else if r.contains("close message") && r.contains("OpenSyn") {
            Self::PasswordRefused(r)
        } else {
            Self::Unreachable(r)
        }
    }

    /// The learner said no (retrying will not help), as opposed to not answering.
    #[must_use]
    pub fn is_refusal(&self) -> bool {
        !matches!(self, Self::Unreachable(_))
    }

    /// A short name of the cause (`certificate`, `learner-certificate`, `password`, `unreachable`).
    #[must_use]
    pub fn cause(&self) -> &'static str {
        match self {
            Self::Unreachable(_) => "unreachable",
            Self::CertificateRefused(_) => "certificate",
            Self::LearnerUntrusted(_) => "learner-certificate",
            Self::PasswordRefused(_) => "password",
        }
    }

    /// What the user should read: the cause, what to check, and Zenoh's words.
    #[must_use]
    pub fn explain(&self, host: &str) -> String {
        match self {
            Self::Unreachable(r) => format!("the learner is unreachable ({r})"),
            Self::CertificateRefused(r) => format!(
                "the learner refused this host's certificate ({r}): {host}.pem is not signed by the run's CA \
                 (or has expired); copy {host}.pem and {host}.key from the learner host's `broker certs` output"
            ),
            Self::LearnerUntrusted(r) => format!(
                "this host does not trust the learner's certificate ({r}): ca.pem is not the run's CA; copy it \
                 from the learner host's `broker certs` output"
            ),
            Self::PasswordRefused(r) => format!(
                "the learner refused this host's password (the TLS link held, then the learner closed it at \
                 Zenoh's user/password check: {}): {host}.password is not the one in the run's users.txt",
                r.split(" on: ").next().unwrap_or(r)
            ),
        }
    }
}

/// A host the learner refused, as the learner host saw it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LearnerRefusal {
    /// `certificate` or `password`.
    pub cause: &'static str,
    /// Who, as a phrase: for a password the certificate name of the TLS link accepted last (the
    /// refused host, unless two hosts connect at the same moment); for a certificate the peer's
    /// address (its certificate is not trusted, so its name is not either).
    pub who: String,
    /// Zenoh's or rustls' words.
    pub reason: String,
}

/// What the watch counted in this process.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Counts {
    /// TLS links refused (a certificate not signed by the run's CA, a failed handshake).
    pub refused_certificates: u64,
    /// Links refused at the user/password check.
    pub refused_passwords: u64,
    /// Messages the learner's ACL denied, by kind (`Put`, `DeclareSubscriber`, …).
    pub acl_denied: BTreeMap<String, u64>,
}

#[derive(Default)]
struct State {
    link_failures: VecDeque<LinkFailure>,
    learner_refusals: VecDeque<LearnerRefusal>,
    counts: Counts,
    /// (address, certificate name) of the TLS link accepted last.
    last_tls: Option<(String, String)>,
}

static STATE: Mutex<Option<State>> = Mutex::new(None);
/// Most undrained entries kept (a host that never looks keeps only the newest).
const KEEP: usize = 64;

fn with_state<T>(f: impl FnOnce(&mut State) -> T) -> T {
    let mut g = STATE.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    f(g.get_or_insert_with(State::default))
}

/// The link failures seen since the last call, oldest first.
#[must_use]
pub fn take_link_failures() -> Vec<LinkFailure> {
    with_state(|s| s.link_failures.drain(..).collect())
}

/// The hosts the learner refused since the last call, oldest first.
#[must_use]
pub fn take_learner_refusals() -> Vec<LearnerRefusal> {
    with_state(|s| s.learner_refusals.drain(..).collect())
}

/// The counters so far.
#[must_use]
pub fn counts() -> Counts {
    with_state(|s| s.counts.clone())
}

const CONNECT: &str = "zenoh::net::runtime::orchestrator";
const ACCEPT: &str = "zenoh_transport::unicast::establishment::accept";
const TLS: &str = "zenoh_link_tls::unicast";
const ACL: &str = "zenoh::net::routing::interceptor::access_control";

/// Feeds one log message of `target` to the watch (what [`layer`] does with each event; public
/// for tests).
pub fn observe(target: &str, message: &str) {
    with_state(|s| {
        if target.starts_with(CONNECT) {
            if let Some(rest) = message.strip_prefix("Unable to connect to configured peer ") {
                let why = rest.split_once("! ").map_or(rest, |(_, w)| w);
                let why = why.rsplit_once(". Retry in").map_or(why, |(w, _)| w);
                push(&mut s.link_failures, LinkFailure::classify(why));
            }
        } else if target.starts_with(ACCEPT) {
            if message.contains("Invalid password") || message.contains("Invalid user") {
                s.counts.refused_passwords += 1;
                let who = match &s.last_tls {
                    Some((addr, cn)) => format!("the host is {cn} (certificate name of the TLS link accepted last, from {addr})"),
                    None => "the host is unknown".to_owned(),
                };
                let reason = if message.contains("Invalid user") { "unknown user" } else { "wrong password" };
                push(&mut s.learner_refusals, LearnerRefusal { cause: "password", who, reason: reason.to_owned() });
            }
        } else if target.starts_with(TLS) {
            // Our patch's lines: "accepted a TLS link from <addr>: certificate <cn>" and
            // "refused a TLS link from <addr>: <why>".
            if let Some(rest) = message.strip_prefix("accepted a TLS link from ") {
                if let Some((addr, cn)) = rest.split_once(": certificate ") {
                    s.last_tls = Some((addr.to_owned(), cn.to_owned()));
                }
            } else if let Some(rest) = message.strip_prefix("refused a TLS link from ") {
                s.counts.refused_certificates += 1;
                let (addr, why) = rest.split_once(": ").unwrap_or((rest, ""));
                let who = format!("the host is at {addr} (a certificate not signed by this run's CA, or expired)");
                push(&mut s.learner_refusals, LearnerRefusal { cause: "certificate", who, reason: why.to_owned() });
            }
        } else if target.starts_with(ACL) && message.contains(" is unauthorized to ") {
            // "... <zid> [on <subject>] is unauthorized to <Message> on <key>"
            let kind = message.split(" is unauthorized to ").nth(1).and_then(|r| r.split(' ').next()).unwrap_or("?");
            *s.counts.acl_denied.entry(kind.to_owned()).or_default() += 1;
        }
    });
}

fn push<T>(q: &mut VecDeque<T>, x: T) {
    if q.len() == KEEP {
        q.pop_front();
    }
    q.push_back(x);
}

/// The tracing layer: only the events above reach it (its own filter; the printed log's filter
/// is separate).
pub fn layer<S>() -> impl Layer<S>
where
    S: Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
{
    let targets = Targets::new()
        .with_target(CONNECT, Level::DEBUG)
        .with_target(ACCEPT, Level::DEBUG)
        .with_target(TLS, Level::INFO)
        .with_target(ACL, Level::TRACE);
    Watch.with_filter(targets)
}

struct Watch;

struct Message(String);

impl Visit for Message {
    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0.push_str(value);
        }
    }

    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

impl<S: Subscriber> Layer<S> for Watch {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let mut m = Message(String::new());
        event.record(&mut m);
        observe(event.metadata().target(), &m.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Zenoh 1.10.2's words, as its log printed them here (a run with a wrong password, one with
    // another CA's certificate, and no learner at all).
    const PASSWORD: &str = "Unable to connect to configured peer tls/127.0.0.1:17555! Received a close message (reason GENERIC) in response to an OpenSyn on: TransportLinkUnicast { link: Link { src: tls/127.0.0.1:34904, dst: tls/127.0.0.1:17555, mtu: 49152, is_reliable: true, is_streamed: true } } at /root/.cargo/registry/src/zenoh-transport-1.10.2/src/unicast/establishment/open.rs:526.. Retry in 1s.";
    const FOREIGN: &str = "Unable to connect to configured peer tls/127.0.0.1:17555! received fatal alert: DecryptError at vendor/zenoh-link-tls/src/unicast.rs:213.. Retry in 1s.";
    const UNTRUSTED: &str = "Unable to connect to configured peer tls/127.0.0.1:17555! invalid peer certificate: BadSignature at vendor/zenoh-link-tls/src/unicast.rs:213.. Retry in 2s.";
    const DOWN: &str = "Unable to connect to configured peer tls/127.0.0.1:17555! Can not create a new TLS link bound to 127.0.0.1:17555: Connection refused (os error 111). Retry in 4s.";

    #[test]
    fn connect_failures_are_told_apart_by_zenohs_words() {
        let _ = take_link_failures();
        for m in [PASSWORD, FOREIGN, UNTRUSTED, DOWN] {
            observe("zenoh::net::runtime::orchestrator", m);
        }
        observe("zenoh::net::runtime::orchestrator", "Try to connect: tls/127.0.0.1:17555");
        observe("dribble_learner", PASSWORD);
        let got = take_link_failures();
        let causes: Vec<_> = got.iter().map(LinkFailure::cause).collect();
        assert_eq!(causes, ["password", "certificate", "learner-certificate", "unreachable"]);
        assert_eq!(got.iter().map(LinkFailure::is_refusal).collect::<Vec<_>>(), [true, true, true, false]);
        assert!(got[0].explain("hostc").contains("hostc.password"), "{}", got[0].explain("hostc"));
        assert!(!got[0].explain("hostc").contains("TransportLinkUnicast"), "{}", got[0].explain("hostc"));
        assert!(got[1].explain("hostc").contains("hostc.pem is not signed by the run's CA"));
        assert!(got[1].explain("hostc").contains("(received fatal alert: DecryptError)"), "{}", got[1].explain("hostc"));
        assert!(got[2].explain("hostc").contains("ca.pem is not the run's CA"));
        assert!(got[3].explain("hostc").contains("Connection refused"));
        assert!(take_link_failures().is_empty(), "taken once");
    }

    #[test]
    fn the_learner_side_names_the_refused_host_and_counts_acl_denials() {
        let _ = take_learner_refusals();
        let before = counts();
        observe(TLS, "accepted a TLS link from 127.0.0.1:36888: certificate hostc");
        observe(ACCEPT, "UsrPwd extension - Recv OpenSyn. Invalid password. at usrpwd.rs:424.");
        observe(TLS, "refused a TLS link from 127.0.0.1:36900: invalid peer certificate: BadSignature");
        observe(ACL, "Using cached result: 1a2b is unauthorized to Put on dribble/r/weights");
        observe(ACL, "1a2b on hostc is unauthorized to Put on dribble/r/rollouts/hostb");
        observe(ACL, "1a2b on hostc is authorized to Put on dribble/r/rollouts/hostc");
        let r = take_learner_refusals();
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].cause, r[0].reason.as_str()), ("password", "wrong password"));
        assert!(r[0].who.starts_with("the host is hostc ") && r[0].who.contains("127.0.0.1:36888"), "{}", r[0].who);
        assert_eq!(r[1].cause, "certificate");
        assert!(r[1].who.starts_with("the host is at 127.0.0.1:36900 "), "{}", r[1].who);
        assert_eq!(r[1].reason, "invalid peer certificate: BadSignature");
        let after = counts();
        assert_eq!(after.refused_passwords - before.refused_passwords, 1);
        assert_eq!(after.refused_certificates - before.refused_certificates, 1);
        let put = |c: &Counts| c.acl_denied.get("Put").copied().unwrap_or(0);
        assert_eq!(put(&after) - put(&before), 2);
    }
}
