//! Checkpoints: weights as safetensors, metadata as MessagePack with named fields, both written
//! atomically (temp file, fsync, rename, fsync of the directory); the last K and the best kept.
//!
//! The main loop only serialises ([`Checkpoint::of`], a copy in memory); the files are written
//! by the disk writer thread (`writer.rs`), so a slow disk never holds up training or its
//! heartbeat. Every I/O error names the file and the filesystem it is on; a failed save removes
//! its temp files.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use tch::{nn, Kind};

use dribble_policy::{checkpoint_stem, complete_checkpoints};

use crate::model::ModelSpec;

/// What a checkpoint records besides the weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Iterations completed.
    pub iteration: u64,
    /// Version of the policy in the weights.
    pub policy_version: u64,
    /// Env steps consumed so far.
    pub env_steps: u64,
    /// Learning rate at save time.
    pub learning_rate: f64,
    /// Mean return of the last 20 episodes at save time (NaN if none yet).
    pub mean_return: f64,
    /// Best mean return so far.
    pub best_return: f64,
    /// Wall-clock seconds of training so far.
    pub wall_time_s: f64,
    /// Network shapes (checked against the config on resume).
    pub model: ModelSpec,
    /// The resolved config, as TOML.
    pub config_toml: String,
    /// Note: Adam moments are not saved (tch has no API for it); a resume restarts them.
    pub optimizer_state_saved: bool,
    /// The curriculum stage the run was in (`None` in checkpoints from before stages: the
    /// config's start stage).
    #[serde(default)]
    pub task_stage: Option<u32>,
}

/// A checkpoint in memory: the weights as safetensors bytes and the metadata.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// The safetensors file's bytes.
    pub weights: Vec<u8>,
    /// The metadata.
    pub meta: CheckpointMeta,
}

impl Checkpoint {
    /// Serialises every variable of `vs` (copied now, so training may go on).
    pub fn of(vs: &nn::VarStore, meta: CheckpointMeta) -> Result<Self> {
        let vars = vs.variables();
        let mut named: Vec<(String, tch::Tensor)> = vars.into_iter().collect();
        named.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(Self { weights: safetensors_bytes(&named)?, meta })
    }
}

/// The safetensors encoding of float32 tensors: an 8-byte little-endian header length, a JSON
/// header of name → dtype, shape and byte range (padded with spaces to 8 bytes), then the data.
pub fn safetensors_bytes(tensors: &[(String, tch::Tensor)]) -> Result<Vec<u8>> {
    let mut header = String::from("{");
    let mut data: Vec<u8> = Vec::new();
    for (i, (name, t)) in tensors.iter().enumerate() {
        anyhow::ensure!(name.bytes().all(|b| b.is_ascii_graphic() && b != b'"' && b != b'\\'), "tensor name {name:?}");
        let flat = t.detach().to_device(tch::Device::Cpu).to_kind(Kind::Float).contiguous().view([-1]);
        let values = Vec::<f32>::try_from(&flat)?;
        let start = data.len();
        data.extend(values.iter().flat_map(|v| v.to_le_bytes()));
        let shape: Vec<String> = t.size().iter().map(ToString::to_string).collect();
        if i > 0 {
            header.push(',');
        }
        header.push_str(&format!(
            "\"{name}\":{{\"dtype\":\"F32\",\"shape\":[{}],\"data_offsets\":[{start},{}]}}",
            shape.join(","),
            data.len()
        ));
    }
    header.push('}');
    while header.len() % 8 != 0 {
        header.push(' ');
    }
    let mut out = Vec::with_capacity(8 + header.len() + data.len());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&data);
    Ok(out)
}

/// Where `path` lives: the filesystem's mount point, device and free bytes (for error messages,
/// so "no space left" says which device is full).
#[must_use]
pub fn describe_filesystem(path: &Path) -> String {
    let probe = path.ancestors().find(|p| p.exists()).unwrap_or(Path::new("/"));
    let abs = probe.canonicalize().unwrap_or_else(|_| probe.to_path_buf());
    let mounts = fs::read_to_string("/proc/self/mounts").unwrap_or_default();
    let mount = mounts
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            Some((f.next()?, f.next()?, f.next()?))
        })
        .filter(|(_, at, _)| abs.starts_with(at))
        .max_by_key(|(_, at, _)| at.len());
    let free = free_bytes(&abs).map_or_else(String::new, |b| format!(", {b} bytes free"));
    match mount {
        Some((dev, at, fstype)) => format!("filesystem {at} on {dev} ({fstype}{free})"),
        None => format!("filesystem of {}{free}", abs.display()),
    }
}

fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    let mut s = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `c` is a NUL-terminated path and `s` is a properly sized out-parameter.
    let rc = unsafe { libc::statvfs(c.as_ptr(), s.as_mut_ptr()) };
    // SAFETY: statvfs returned 0, so it filled `s`.
    (rc == 0).then(|| unsafe { s.assume_init() }).map(|s| s.f_bavail * s.f_frsize)
}

/// Context for an I/O failure on `path`: what was done, the file and its filesystem.
pub fn io_context(what: &str, path: &Path) -> String {
    format!("{what} {} ({})", path.display(), describe_filesystem(path))
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Writes `bytes` to `path` atomically: `tmp` (created, written, fsynced), renamed over `path`,
/// the directory fsynced. On failure `tmp` is removed and the error names the file.
fn write_atomic(path: &Path, tmp: &Path, bytes: &[u8]) -> Result<()> {
    let result = (|| -> Result<()> {
        let mut f = File::create(tmp).with_context(|| io_context("create", tmp))?;
        f.write_all(bytes).with_context(|| io_context("write", tmp))?;
        f.sync_all().with_context(|| io_context("fsync", tmp))?;
        fs::rename(tmp, path).with_context(|| io_context("rename onto", path))?;
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(tmp);
    }
    result?;
    if let Some(dir) = path.parent() {
        sync_dir(dir);
    }
    Ok(())
}

fn names(dir: &Path, stem: &str) -> (PathBuf, PathBuf) {
    (dir.join(format!("{stem}.safetensors")), dir.join(format!("{stem}.msgpack")))
}

fn tmp_name(dir: &Path, file: &Path) -> PathBuf {
    dir.join(format!(".tmp-{}", file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()))
}

/// Removes temp files a killed writer left in `dir` (`.tmp-*`).
pub fn remove_temp_files(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(".tmp-") {
            let _ = fs::remove_file(e.path());
        }
    }
}

/// Saves `ckpt` as `ckpt-<iteration>`; the metadata file is written last, so its presence marks
/// a complete checkpoint. Keeps the newest `keep` and, when `is_best`, `best`.
pub fn save(dir: &Path, ckpt: &Checkpoint, keep: usize, is_best: bool) -> Result<PathBuf> {
    fs::create_dir_all(dir).with_context(|| io_context("create", dir))?;
    let (weights, meta_path) = names(dir, &checkpoint_stem(ckpt.meta.iteration));
    let meta = rmp_serde::to_vec_named(&ckpt.meta)?;
    write_atomic(&weights, &tmp_name(dir, &weights), &ckpt.weights)?;
    write_atomic(&meta_path, &tmp_name(dir, &meta_path), &meta)?;
    if is_best {
        let (bw, bm) = names(dir, "best");
        write_atomic(&bw, &tmp_name(dir, &bw), &ckpt.weights)?;
        write_atomic(&bm, &tmp_name(dir, &bm), &meta)?;
    }
    let mut all = list(dir)?;
    all.sort_unstable();
    while all.len() > keep {
        let (w, m) = names(dir, &checkpoint_stem(all.remove(0)));
        let _ = fs::remove_file(m);
        let _ = fs::remove_file(w);
    }
    Ok(weights)
}

/// Iterations of the complete checkpoints in `dir` (`dribble_policy::complete_checkpoints`).
pub fn list(dir: &Path) -> Result<Vec<u64>> {
    Ok(complete_checkpoints(dir))
}

/// Reads a checkpoint's metadata file.
pub fn read_meta(path: &Path) -> Result<CheckpointMeta> {
    let bytes = fs::read(path).with_context(|| format!("read {}", path.display()))?;
    rmp_serde::from_slice(&bytes).with_context(|| format!("decode {}", path.display()))
}

/// The newest complete checkpoint: its weights path and metadata.
pub fn latest(dir: &Path) -> Result<Option<(PathBuf, CheckpointMeta)>> {
    let Some(it) = list(dir)?.into_iter().max() else { return Ok(None) };
    let (w, m) = names(dir, &checkpoint_stem(it));
    Ok(Some((w, read_meta(&m)?)))
}

/// The best checkpoint (`best`), if one was written: its weights path and metadata.
pub fn best(dir: &Path) -> Result<Option<(PathBuf, CheckpointMeta)>> {
    let (w, m) = names(dir, "best");
    if !(w.exists() && m.exists()) {
        return Ok(None);
    }
    Ok(Some((w, read_meta(&m)?)))
}
