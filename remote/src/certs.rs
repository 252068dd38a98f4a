//! `broker certs`: one run CA, the learner's key pair (its SAN is the address hosts connect to),
//! one key pair per worker host (CN = host name) and a user/password per host.
//!
//! Layout of the output directory (the learner keeps all of it; each host gets `ca.pem`,
//! `<host>.pem`, `<host>.key` and `<host>.password`):
//!
//! | file | what |
//! |---|---|
//! | `ca.pem`, `ca.key` | the run CA (keep `ca.key` off the worker hosts) |
//! | `learner.pem`, `learner.key` | the learner's certificate, SAN = `--learner-address` |
//! | `<host>.pem`, `<host>.key` | a worker host's certificate, CN = SAN = `<host>` |
//! | `<host>.password` | that host's Zenoh user/password (`<host>:<password>`) |
//! | `users.txt` | the learner's Zenoh user dictionary, one `user:password` per line |
//! | `hosts.txt` | the host names, one per line (the learner's ACL subjects) |

use std::io::Read;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rcgen::{BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair, KeyUsagePurpose};

/// What `broker certs` makes.
#[derive(Debug, Clone)]
pub struct CertsArgs {
    /// Output directory (created; existing files are not overwritten).
    pub out: PathBuf,
    /// Addresses (IP or DNS name) worker hosts reach the learner by: its certificate's SANs.
    pub learner_addresses: Vec<String>,
    /// Worker host names.
    pub hosts: Vec<String>,
    /// Validity in days.
    pub days: u32,
}

/// Whether `name` may be a host name here (it becomes a file name, a CN and a Zenoh user).
pub fn check_host_name(name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 40
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        && name != "learner"
        && name != "ca"
        && name != "users"
        && name != "hosts";
    if !ok {
        bail!("host name {name:?} is not allowed: 1 to 40 characters from [A-Za-z0-9_-], not learner/ca/users/hosts");
    }
    Ok(())
}

fn random_password() -> Result<String> {
    let mut bytes = [0u8; 18];
    std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut bytes)).context("read /dev/urandom")?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

fn write_new(path: &Path, text: &str, private: bool) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(if private { 0o600 } else { 0o644 })
        .open(path)
        .with_context(|| format!("create {} (it must not exist yet)", path.display()))?;
    f.write_all(text.as_bytes())?;
    Ok(())
}

fn leaf_params(cn: &str, sans: &[String], days: u32) -> Result<CertificateParams> {
    let mut p = CertificateParams::new(sans.to_vec()).with_context(|| format!("SANs {sans:?}"))?;
    p.distinguished_name.push(DnType::CommonName, cn);
    p.is_ca = IsCa::NoCa;
    p.key_usages = vec![KeyUsagePurpose::DigitalSignature, KeyUsagePurpose::KeyEncipherment];
    p.extended_key_usages = vec![ExtendedKeyUsagePurpose::ServerAuth, ExtendedKeyUsagePurpose::ClientAuth];
    p.not_before = rcgen::date_time_ymd(2024, 1, 1);
    let (y, m, d) = expiry(days);
    p.not_after = rcgen::date_time_ymd(y, m, d);
    Ok(p)
}

/// The date `days` from now (rcgen takes a calendar date; Hinnant's civil-from-days).
fn expiry(days: u32) -> (i32, u8, u8) {
    let now_days = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs() / 86_400).unwrap_or(0);
    let z = now_days as i64 + i64::from(days) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y as i32, m as u8, d as u8)
}

/// Makes the run's CA and key pairs; returns the files written.
pub fn make(args: &CertsArgs) -> Result<Vec<PathBuf>> {
    if args.hosts.is_empty() {
        bail!("--hosts is empty: name at least one worker host");
    }
    if args.learner_addresses.is_empty() {
        bail!("--learner-address is empty: name the address hosts connect to (e.g. 10.77.0.1)");
    }
    for h in &args.hosts {
        check_host_name(h)?;
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("create {}", args.out.display()))?;
    let mut written = Vec::new();
    let mut put = |name: &str, text: &str, private: bool| -> Result<()> {
        let p = args.out.join(name);
        write_new(&p, text, private)?;
        written.push(p);
        Ok(())
    };

    let ca_key = KeyPair::generate()?;
    let mut ca = CertificateParams::new(Vec::<String>::new())?;
    ca.distinguished_name.push(DnType::CommonName, "dribble run CA");
    ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign, KeyUsagePurpose::DigitalSignature];
    ca.not_before = rcgen::date_time_ymd(2024, 1, 1);
    let (y, m, d) = expiry(args.days);
    ca.not_after = rcgen::date_time_ymd(y, m, d);
    let ca_cert = ca.self_signed(&ca_key)?;
    put("ca.pem", &ca_cert.pem(), false)?;
    put("ca.key", &ca_key.serialize_pem(), true)?;
    let issuer = Issuer::new(ca, ca_key);

    let key = KeyPair::generate()?;
    let cert = leaf_params("learner", &args.learner_addresses, args.days)?.signed_by(&key, &issuer)?;
    put("learner.pem", &cert.pem(), false)?;
    put("learner.key", &key.serialize_pem(), true)?;

    let mut users = String::new();
    for h in &args.hosts {
        let key = KeyPair::generate()?;
        let cert = leaf_params(h, std::slice::from_ref(h), args.days)?.signed_by(&key, &issuer)?;
        put(&format!("{h}.pem"), &cert.pem(), false)?;
        put(&format!("{h}.key"), &key.serialize_pem(), true)?;
        let password = random_password()?;
        put(&format!("{h}.password"), &format!("{h}:{password}\n"), true)?;
        users.push_str(&format!("{h}:{password}\n"));
    }
    put("users.txt", &users, true)?;
    put("hosts.txt", &(args.hosts.join("\n") + "\n"), false)?;
    Ok(written)
}

/// The certificates directory of `remote.certs_dir` (the broker writes it absolute; relative
/// paths are taken from the working directory); an error names the key when it is missing.
pub fn resolve_dir(certs_dir: &str) -> Result<PathBuf> {
    let p = PathBuf::from(certs_dir);
    if !p.is_dir() {
        bail!("remote.certs_dir = {certs_dir:?} is not a directory: make it with `broker certs --out DIR ...`");
    }
    p.canonicalize().with_context(|| format!("resolve {}", p.display()))
}
