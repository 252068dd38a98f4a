//! "Hosts" on one machine for multi-host tests and benchmarks (root only): one network namespace
//! per host, the first one (the hub) joined to every other host by a veth pair of its own
//! (10.77.<i>.1 at the hub, 10.77.<i>.2 at host i; a bridge in the hub stalled TCP flows in
//! both directions here), and per host one holder process with its own IPC and mount namespaces and a
//! private tmpfs on `/dev/shm` and `/tmp/iceoryx2` — every process of a host is started inside
//! the holder's namespaces (`nsenter`), so a host's processes share shared memory with each
//! other and with no one else. All addresses (10.77.0.0/16) exist only inside these namespaces;
//! everything is removed on drop.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};

/// Why multi-host tests cannot run here, if they cannot.
#[must_use]
pub fn unavailable() -> Option<String> {
    // SAFETY: geteuid(2) has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Some("needs root (network namespaces)".into());
    }
    for tool in ["ip", "unshare", "nsenter", "mount", "tc"] {
        let found =
            Command::new("sh").args(["-c", &format!("command -v {tool}")]).stdout(Stdio::null()).status().is_ok_and(|s| s.success());
        if !found {
            return Some(format!("needs `{tool}`"));
        }
    }
    None
}

fn run(args: &[&str]) {
    let out = Command::new(args[0]).args(&args[1..]).output().unwrap_or_else(|e| panic!("cannot run {args:?}: {e}"));
    assert!(out.status.success(), "{args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
}

/// One emulated host.
struct Host {
    name: String,
    netns: String,
    /// The veth end inside this host (none for the hub).
    veth: Option<String>,
    /// This host's address (none for the hub, which has one per link).
    address: String,
    /// The hub's address on this host's link.
    hub_address: String,
    holder: Child,
}

/// A set of emulated hosts, removed on drop.
pub struct Hosts {
    hosts: Vec<Host>,
}

impl Hosts {
    /// Creates the hosts `names`; the first is the hub, host i (from 1) is 10.77.<i>.2 and
    /// reaches the hub at 10.77.<i>.1.
    #[must_use]
    pub fn new(names: &[&str]) -> Self {
        let tag = std::process::id() % 100_000;
        let mut me = Self { hosts: Vec::new() };
        for (i, name) in names.iter().enumerate() {
            let netns = format!("dr{tag}-{name}");
            let _ = Command::new("ip").args(["netns", "del", &netns]).stderr(Stdio::null()).status();
            run(&["ip", "netns", "add", &netns]);
            run(&["ip", "-n", &netns, "link", "set", "lo", "up"]);
            let (address, hub_address) = (format!("10.77.{i}.2"), format!("10.77.{i}.1"));
            let veth = if i == 0 {
                None
            } else {
                let hub = me.hosts[0].netns.clone();
                let (inner, outer) = (format!("vh{tag}x{i}"), format!("vb{tag}x{i}"));
                run(&["ip", "link", "add", &inner, "type", "veth", "peer", "name", &outer]);
                run(&["ip", "link", "set", &inner, "netns", &netns]);
                run(&["ip", "link", "set", &outer, "netns", &hub]);
                run(&["ip", "-n", &hub, "addr", "add", &format!("{hub_address}/24"), "dev", &outer]);
                run(&["ip", "-n", &hub, "link", "set", &outer, "up"]);
                run(&["ip", "-n", &netns, "addr", "add", &format!("{address}/24"), "dev", &inner]);
                run(&["ip", "-n", &netns, "link", "set", &inner, "up"]);
                Some(inner)
            };
            let script = "mount -t tmpfs tmpfs /dev/shm && mkdir -p /tmp/iceoryx2 && mount -t tmpfs tmpfs /tmp/iceoryx2 && echo ready && exec sleep 1000000";
            let mut holder = Command::new("ip")
                .args(["netns", "exec", &netns, "unshare", "--ipc", "--mount", "--propagation", "private", "--", "sh", "-c", script])
                .stdout(Stdio::piped())
                .stdin(Stdio::null())
                .spawn()
                .expect("start a namespace holder");
            let mut line = String::new();
            BufReader::new(holder.stdout.take().expect("piped")).read_line(&mut line).expect("holder output");
            assert_eq!(line.trim(), "ready", "the holder of {name} did not come up");
            me.hosts.push(Host { name: (*name).to_owned(), netns, veth, address, hub_address, holder });
        }
        me
    }

    fn host(&self, name: &str) -> &Host {
        self.hosts.iter().find(|h| h.name == name).unwrap_or_else(|| panic!("no host {name}"))
    }

    /// Host `name`'s address on its link to the hub.
    #[must_use]
    pub fn address(&self, name: &str) -> String {
        self.host(name).address.clone()
    }

    /// The hub's address as host `name` reaches it.
    #[must_use]
    pub fn hub_address(&self, name: &str) -> String {
        self.host(name).hub_address.clone()
    }

    /// A command that runs `program` in directory `cwd` on host `name` (its network, IPC and
    /// mount namespaces; entering a mount namespace resets the working directory, hence `cwd`).
    #[must_use]
    pub fn command(&self, name: &str, program: &std::path::Path, cwd: &std::path::Path) -> Command {
        let mut c = Command::new("nsenter");
        c.args(["-t", &self.host(name).holder.id().to_string(), "-n", "-m", "-i"])
            .arg(format!("--wd={}", cwd.display()))
            .arg("--")
            .arg(program);
        c
    }

    /// Takes host `name`'s link down or up.
    pub fn set_link(&self, name: &str, up: bool) {
        let h = self.host(name);
        let veth = h.veth.as_deref().expect("the hub has no link of its own");
        run(&["ip", "-n", &h.netns, "link", "set", veth, if up { "up" } else { "down" }]);
    }

    /// Limits host `name`'s outgoing rate (`tbf`), e.g. `"200mbit"`.
    pub fn rate_limit(&self, name: &str, rate: &str) {
        let h = self.host(name);
        let veth = h.veth.as_deref().expect("the hub has no link of its own");
        run(&[
            "ip", "netns", "exec", &h.netns, "tc", "qdisc", "replace", "dev", veth, "root", "tbf", "rate", rate, "burst", "256kbit",
            "latency", "50ms",
        ]);
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for h in &mut self.hosts {
            let _ = h.holder.kill();
            let _ = h.holder.wait();
        }
        // Deleting a namespace deletes the veth ends in it (and so their peers).
        for h in self.hosts.iter().rev() {
            let _ = Command::new("ip").args(["netns", "del", &h.netns]).status();
        }
    }
}
