//! The Zenoh session configs of both gateways: peer mode, no scouting, mutual TLS with the
//! run's CA, user/password on top, and on the learner an ACL that denies everything not listed.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use serde_json::json;

/// Transport settings both sides share.
#[derive(Debug, Clone, Copy)]
pub struct Link {
    /// A Block put stuck this long closes the session, s.
    pub block_timeout_s: f64,
    /// Link lease, s.
    pub lease_s: f64,
}

fn file(dir: &Path, name: &str) -> Result<String> {
    let p: PathBuf = dir.join(name);
    if !p.is_file() {
        bail!("{} is missing: make the run's certificates with `broker certs` (see README, Remote hosts)", p.display());
    }
    let p = p.canonicalize().with_context(|| format!("resolve {}", p.display()))?;
    Ok(p.to_string_lossy().into_owned())
}

fn transport(link: Link, tls: serde_json::Value, auth: serde_json::Value) -> serde_json::Value {
    json!({
        "link": {
            "tls": tls,
            "tx": {
                "lease": (link.lease_s * 1000.0).round() as u64,
                "queue": {
                    // 16 batches (the most Zenoh takes, default 2) on the data priority: a chunk
                    // is megabytes, and with 2 the sender waits on the link task every 128 KiB.
                    "size": { "data": 16 },
                    "congestion_control": { "block": { "wait_before_close": (link.block_timeout_s * 1e6).round() as u64 } },
                },
            },
            // Whole chunks are megabytes: a larger receive buffer keeps the link busy.
            "rx": { "buffer_size": 4 * 1024 * 1024 },
        },
        "auth": auth,
    })
}

fn base(transport: serde_json::Value) -> serde_json::Value {
    json!({
        "mode": "peer",
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": transport,
        "adminspace": { "enabled": false },
    })
}

fn to_config(v: &serde_json::Value) -> Result<zenoh::Config> {
    zenoh::Config::from_json5(&v.to_string()).map_err(|e| anyhow::anyhow!("zenoh config: {e}"))
}

/// The host names in `certs_dir/hosts.txt`.
pub fn hosts(certs_dir: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(file(certs_dir, "hosts.txt")?)?;
    Ok(text.lines().map(str::trim).filter(|l| !l.is_empty()).map(str::to_owned).collect())
}

/// The ACL of the learner: default deny; each host may put its own rollouts, query the join and
/// the weights, subscribe to weights and its own credits and declare its own liveliness; only
/// the learner's session puts weights and credits.
fn acl(run: &str, hosts: &[String]) -> serde_json::Value {
    let k = |rest: &str| crate::key(run, rest);
    let mut rules = vec![json!({
        "id": "learner-out",
        "permission": "allow",
        "flows": ["egress"],
        "messages": ["put", "reply", "declare_subscriber", "declare_queryable", "liveliness_token",
                     "declare_liveliness_subscriber", "liveliness_query"],
        "key_exprs": [k("**")],
    })];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for h in hosts {
        let id = format!("host-{h}");
        rules.push(json!({
            "id": format!("{id}-put"),
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["put"],
            "key_exprs": [k(&format!("rollouts/{h}"))],
        }));
        rules.push(json!({
            "id": format!("{id}-read"),
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["declare_subscriber", "query"],
            "key_exprs": [k("weights"), k(&format!("credits/{h}")), k(&format!("join/{h}")), k("done")],
        }));
        rules.push(json!({
            "id": format!("{id}-alive"),
            "permission": "allow",
            "flows": ["ingress"],
            "messages": ["liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
            "key_exprs": [k(&format!("alive/host/{h}")), k("alive/learner")],
        }));
        subjects.push(json!({ "id": id, "cert_common_names": [h], "usernames": [h] }));
        policies.push(json!({
            "rules": ["learner-out", format!("{id}-put"), format!("{id}-read"), format!("{id}-alive")],
            "subjects": [id],
        }));
    }
    json!({ "enabled": true, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies })
}

/// The learner gateway's session: listens on `listen` only.
pub fn learner(listen: &str, certs_dir: &Path, run: &str, link: Link) -> Result<zenoh::Config> {
    let tls = json!({
        "root_ca_certificate": file(certs_dir, "ca.pem")?,
        "listen_private_key": file(certs_dir, "learner.key")?,
        "listen_certificate": file(certs_dir, "learner.pem")?,
        "enable_mtls": true,
        "close_link_on_expiration": true,
    });
    let auth = json!({ "usrpwd": { "dictionary_file": file(certs_dir, "users.txt")? } });
    let mut v = base(transport(link, tls, auth));
    v["listen"] = json!({ "endpoints": [listen] });
    v["connect"] = json!({ "endpoints": [] });
    v["access_control"] = acl(run, &hosts(certs_dir)?);
    to_config(&v)
}

/// A worker host's session: connects to `endpoint` (retrying forever, as Zenoh peers do) with
/// the host's certificate and password from `certs_dir`.
pub fn host(endpoint: &str, certs_dir: &Path, host: &str, link: Link) -> Result<zenoh::Config> {
    if !endpoint.starts_with("tls/") {
        bail!("endpoint {endpoint:?} is not allowed: a tls/<address>:<port> endpoint (mutual TLS only)");
    }
    let tls = json!({
        "root_ca_certificate": file(certs_dir, "ca.pem")?,
        "connect_private_key": file(certs_dir, &format!("{host}.key"))?,
        "connect_certificate": file(certs_dir, &format!("{host}.pem"))?,
        "enable_mtls": true,
        "close_link_on_expiration": true,
    });
    let secret = std::fs::read_to_string(file(certs_dir, &format!("{host}.password"))?)?;
    let Some((user, password)) = secret.trim().split_once(':') else {
        bail!("{host}.password must hold one line user:password");
    };
    let auth = json!({ "usrpwd": { "user": user, "password": password } });
    let mut v = base(transport(link, tls, auth));
    v["listen"] = json!({ "endpoints": [] });
    v["connect"] = json!({ "endpoints": [endpoint] });
    to_config(&v)
}
