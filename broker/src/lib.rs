//! The broker: owns a training run. It resolves and validates the config, creates the run
//! directory, spawns the learner and W workers, restarts what dies (workers with backoff, the
//! learner from its last checkpoint), and on Ctrl-C stops every child and removes the run's
//! shared memory.

pub mod plot;
pub mod remote;

use std::fs::{self, File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use dribble_core::RunId;
use dribble_task::config::TrainConfig;

/// Exit code for refused input.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code of the learner for refused input (it is not restarted).
const LEARNER_BAD_INPUT: i32 = 2;

/// A refusal of user input (exit code 2).
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// What `broker train` was asked.
#[derive(Debug, Clone, Default)]
pub struct TrainArgs {
    /// Config file; the built-in default when absent.
    pub config: Option<PathBuf>,
    /// Overrides `run.name`.
    pub name: Option<String>,
    /// Overrides `run.workers`.
    pub workers: Option<usize>,
    /// Overrides `run.seed`.
    pub seed: Option<u64>,
    /// `section.key=value` overrides, applied last.
    pub set: Vec<String>,
    /// Continue this run directory instead of creating one.
    pub resume: Option<PathBuf>,
    /// Start a new run from this checkpoint's networks (`run.init_from`; the stage switch).
    pub init: Option<PathBuf>,
    /// Overrides `curriculum.start_stage`.
    pub stage: Option<u32>,
    /// Parent of new run directories.
    pub runs_dir: PathBuf,
    /// This run id instead of a fresh one (hosts may `broker join --run <id>` before the run starts).
    pub run_id: Option<String>,
}

/// Removes the files of runs whose processes are all gone (`dribble_core::run::dead_runs`),
/// saying which; returns the number of paths removed.
pub fn clean_dead_runs() -> usize {
    let mut total = 0;
    for (id, n) in dribble_core::run::remove_dead_runs() {
        dribble_core::note!("broker: removed {n} files of run {id}, whose processes are gone");
        total += n;
    }
    total
}

fn stop_requested() -> bool {
    dribble_core::signals::termination_requested()
}

/// Resolves the config: file (or default), then flags, then `--set`; validated.
pub fn resolve_config(args: &TrainArgs) -> Result<TrainConfig> {
    let mut config_dir = None;
    let mut cfg = if let Some(dir) = &args.resume {
        let path = dir.join("config.toml");
        let text =
            fs::read_to_string(&path).map_err(|e| BadInput(format!("--resume {}: cannot read {}: {e}", dir.display(), path.display())))?;
        TrainConfig::from_toml(&text).map_err(|e| BadInput(e.to_string()))?
    } else if let Some(path) = &args.config {
        let text = fs::read_to_string(path).map_err(|e| BadInput(format!("--config {}: cannot read the file: {e}", path.display())))?;
        config_dir = path.parent().map(Path::to_path_buf);
        TrainConfig::from_toml(&text).map_err(|e| BadInput(format!("--config {}: {e}", path.display())))?
    } else {
        TrainConfig::default()
    };
    // Stage 2's table first, so that `--set curriculum.stage2.<key>=…` finds it.
    read_stage2_config(&mut cfg, config_dir.as_deref())?;
    if let Some(n) = &args.name {
        cfg.run.name.clone_from(n);
    }
    if let Some(w) = args.workers {
        cfg.run.workers = w;
    }
    if let Some(s) = args.seed {
        cfg.run.seed = s;
    }
    for s in &args.set {
        cfg.set(s).map_err(|e| BadInput(e.to_string()))?;
    }
    if let Some(init) = &args.init {
        if args.resume.is_some() {
            return Err(BadInput("--init starts a new run from another run's networks; --resume continues a run: give one".into()).into());
        }
        let abs = init.canonicalize().map_err(|e| BadInput(format!("--init {}: {e}", init.display())))?;
        cfg.run.init_from = abs.display().to_string();
    } else if !cfg.run.init_from.is_empty() && Path::new(&cfg.run.init_from).is_relative() {
        // A config's own `run.init_from` (configs/dribble-stage2.toml): from the current
        // directory, else the repository.
        let rel = PathBuf::from(&cfg.run.init_from);
        let found = std::env::current_dir()
            .ok()
            .map(|d| d.join(&rel))
            .filter(|p| p.exists())
            .or_else(|| dribble_core::check::repo_root().map(|r| r.join(&rel)).filter(|p| p.exists()));
        let abs = found.ok_or_else(|| {
            BadInput(format!("run.init_from = {:?}: no such directory or file here or in the repository", cfg.run.init_from))
        })?;
        cfg.run.init_from = abs.canonicalize()?.display().to_string();
    }
    if let Some(stage) = args.stage {
        if args.resume.is_some() {
            return Err(BadInput("--stage sets where a new run starts; a resumed run goes on in the stage it reached".into()).into());
        }
        cfg.curriculum.start_stage = stage;
    }
    // ... and a `stage2_config` given by `--set`.
    read_stage2_config(&mut cfg, config_dir.as_deref())?;
    let errors = cfg.validate();
    if !errors.is_empty() {
        let lines: Vec<String> = errors.iter().map(ToString::to_string).collect();
        return Err(BadInput(lines.join("\n")).into());
    }
    if cfg.remote.enabled() {
        let dir = PathBuf::from(&cfg.remote.certs_dir);
        let abs = dir.canonicalize().map_err(|e| {
            BadInput(format!("remote.certs_dir = {:?}: {e} (make it with `broker certs --out DIR ...`)", cfg.remote.certs_dir))
        })?;
        cfg.remote.certs_dir = abs.display().to_string();
    }
    // A relative robot path: beside the config file (the current directory when there is none;
    // a resumed run's path is already absolute), else in the repository.
    let config_dir = config_dir.filter(|d| !d.as_os_str().is_empty()).or_else(|| std::env::current_dir().ok());
    cfg.resolve_robot_path(config_dir.as_deref(), dribble_core::check::repo_root().as_deref()).map_err(|e| BadInput(e.to_string()))?;
    Ok(cfg)
}

/// `curriculum.stage2_config` → `curriculum.stage2` (that file's `[env.dribble]`), so the run
/// directory's config holds both stages. A relative path: beside the config file, else in the
/// current directory, else in the repository. A config that already has the table keeps it.
fn read_stage2_config(cfg: &mut TrainConfig, config_dir: Option<&Path>) -> Result<()> {
    let c = &cfg.curriculum;
    if c.stage2_config.is_empty() || c.stage2.is_some() {
        return Ok(());
    }
    let rel = PathBuf::from(&c.stage2_config);
    let candidates = [
        config_dir.map(|d| d.join(&rel)),
        std::env::current_dir().ok().map(|d| d.join(&rel)),
        dribble_core::check::repo_root().map(|r| r.join(&rel)),
    ];
    let path = if rel.is_absolute() { Some(rel.clone()) } else { candidates.into_iter().flatten().find(|p| p.is_file()) };
    let path = path.ok_or_else(|| {
        BadInput(format!("curriculum.stage2_config = {:?}: no such file beside the config, here or in the repository", c.stage2_config))
    })?;
    let text = fs::read_to_string(&path).map_err(|e| BadInput(format!("curriculum.stage2_config = {}: {e}", path.display())))?;
    let stage2 = TrainConfig::from_toml(&text).map_err(|e| BadInput(format!("curriculum.stage2_config = {}: {e}", path.display())))?;
    cfg.curriculum.stage2 = Some(stage2.env.dribble);
    Ok(())
}

/// The UTC time as `YYYYmmdd-HHMMSS`, for run directory names.
fn timestamp() -> String {
    jiff::Timestamp::now().strftime("%Y%m%d-%H%M%S").to_string()
}

/// A supervised child process.
struct Supervised {
    label: String,
    /// The child whose exit ends the run (the learner; on a joined host its gateway): exit 0 =
    /// finished, exit 2 = refused input.
    primary: bool,
    /// Its heartbeat file (`dribble_core::heartbeat`).
    heartbeat: PathBuf,
    /// Its log, whose last error line tells one exit from another (crash-loop rule).
    log: PathBuf,
    /// Times it was found hung and killed.
    hangs: u32,
    /// The running child was killed as hung and is not reaped yet (a kill of a stopped or busy
    /// process takes a moment on a loaded machine): not to be found hung again.
    killed_as_hung: bool,
    make: Box<dyn Fn() -> Result<Spawned>>,
    child: Option<Spawned>,
    started: Instant,
    restarts: u32,
    backoff: Duration,
    next_start: Option<Instant>,
    /// The exits in a row that looked alike: (status, last error line), the first one's time.
    same_exits: Option<(String, Instant, u32)>,
}

/// A running child and the thread that copies its stderr, if any (the thread returns the last
/// error line it saw: the log may be on a full disk).
struct Spawned {
    child: Child,
    tee: Option<std::thread::JoinHandle<Option<String>>>,
}

impl Supervised {
    fn new(label: String, run: &RunId, log: PathBuf, make: Box<dyn Fn() -> Result<Spawned>>) -> Self {
        let heartbeat = dribble_core::heartbeat::path(run, &label);
        Self {
            primary: label == "learner",
            label,
            heartbeat,
            log,
            hangs: 0,
            killed_as_hung: false,
            make,
            child: None,
            started: Instant::now(),
            restarts: 0,
            backoff: Duration::from_millis(500),
            next_start: None,
            same_exits: None,
        }
    }

    fn start(&mut self) -> Result<()> {
        // A beat left by the previous incarnation must not vouch for this one.
        let _ = fs::remove_file(&self.heartbeat);
        let spawned = (self.make)()?;
        dribble_core::say!("event=spawned child={} pid={}", self.label, spawned.child.id());
        self.child = Some(spawned);
        self.killed_as_hung = false;
        self.started = Instant::now();
        self.next_start = None;
        Ok(())
    }

    /// Counts an exit for the crash-loop rule; the message that stops the run once `limit`
    /// exits in a row looked alike within `window`.
    fn note_exit(&mut self, status: &str, error: Option<String>, limit: u32, window: Duration) -> Option<String> {
        let error = error.or_else(|| last_error_line(&self.log)).unwrap_or_default();
        let key = format!("{status}: {}", without_numbers(&error));
        let now = Instant::now();
        let (count, first) = match &self.same_exits {
            Some((k, first, n)) if *k == key && now.duration_since(*first) <= window => (n + 1, *first),
            _ => (1, now),
        };
        self.same_exits = Some((key, first, count));
        (count >= limit).then(|| {
            format!(
                "{} exited {count} times in {:.0} s with the same error ({status}): {error}; giving up (run.crash_loop_exits = {limit}); see {}",
                self.label,
                now.duration_since(first).as_secs_f64(),
                self.log.display()
            )
        })
    }
}

/// `line` with every run of digits replaced by `#`: two exits alike but for a thread id, an
/// iteration in a file name or a byte count count as the same error.
fn without_numbers(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    for c in line.chars() {
        if c.is_ascii_digit() {
            if !out.ends_with('#') {
                out.push('#');
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// A line that reports an error: `error:…`, a panic, or a tracing ERROR.
fn is_error_line(line: &str) -> bool {
    line.starts_with("error") || line.contains("panicked at") || line.contains(" ERROR ")
}

/// The last line of `log` that reports an error, from its last 16 KiB.
fn last_error_line(log: &Path) -> Option<String> {
    use std::io::{Read, Seek, SeekFrom};
    let mut f = File::open(log).ok()?;
    let len = f.metadata().ok()?.len();
    f.seek(SeekFrom::Start(len.saturating_sub(16 * 1024))).ok()?;
    let mut tail = Vec::new();
    f.read_to_end(&mut tail).ok()?;
    let text = String::from_utf8_lossy(&tail);
    text.lines().rev().find(|l| is_error_line(l)).map(|l| l.trim().to_owned())
}

fn sibling_binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe()?;
    let dir = exe.parent().context("binary has no directory")?;
    let path = dir.join(name);
    if !path.exists() {
        anyhow::bail!("{} not found next to the broker; build the workspace (scripts/setup.sh)", path.display());
    }
    Ok(path)
}

/// Children get SIGTERM when the broker dies, however it dies (no orphaned workers).
fn die_with_parent(cmd: &mut Command) -> &mut Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: the closure runs in the forked child before exec and only calls prctl(2),
    // sigemptyset/sigaddset and sigprocmask(2), all async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // SIGINT and SIGTERM wait (pending, not lost) until the child has installed its
            // stop latch (`dribble_core::signals::install` unblocks them): a Ctrl-C right after
            // the start stops it cleanly instead of killing it by the default action.
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGINT);
            libc::sigaddset(&mut set, libc::SIGTERM);
            if libc::sigprocmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        })
    }
}

fn log_file(path: &Path) -> Result<File> {
    Ok(OpenOptions::new().create(true).append(true).open(path)?)
}

/// A supervised sim-worker process of run `run_id` with the config at `config_path`.
fn worker_child(bin: &Path, config_path: &Path, run_id: &RunId, w: u32, logs: &Path) -> Supervised {
    let (bin, cfgp, id) = (bin.to_path_buf(), config_path.to_path_buf(), run_id.to_string());
    let log_path = logs.join(format!("worker-{w}.log"));
    let child_log = log_path.clone();
    Supervised::new(
        format!("worker-{w}"),
        run_id,
        log_path,
        Box::new(move || {
            let log = log_file(&child_log)?;
            let child = die_with_parent(&mut Command::new(&bin))
                .args([
                    "--config".as_ref(),
                    cfgp.as_os_str(),
                    "--run-id".as_ref(),
                    id.as_ref(),
                    "--worker-id".as_ref(),
                    w.to_string().as_ref(),
                ])
                .stdout(log.try_clone()?)
                .stderr(log)
                .spawn()?;
            Ok(Spawned { child, tee: None })
        }),
    )
}

/// The run's budget before it starts: env steps and iterations, and hours at the rate the
/// newest earlier run of the same name reached on this machine (its `metrics.csv`), or a note
/// that the progress line shows the ETA once the first iterations are in.
fn budget_line(cfg: &TrainConfig, runs_dir: &Path, this: &Path) -> String {
    let batch = cfg.batch_steps() as u64;
    let ends = [
        (cfg.run.max_env_steps > 0).then_some(cfg.run.max_env_steps),
        (cfg.run.max_iterations > 0).then(|| cfg.run.max_iterations * batch),
    ];
    let Some(end) = ends.into_iter().flatten().min() else {
        return "budget: none (run.max_env_steps and run.max_iterations are 0): it runs until stopped".to_owned();
    };
    let steps = format!("budget: {:.2}M env steps ({} iterations of {batch})", end as f64 / 1e6, end.div_ceil(batch));
    let prefix = format!("{}-", cfg.run.name);
    let mut earlier: Vec<PathBuf> = fs::read_dir(runs_dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p != this && p.file_name().is_some_and(|n| n.to_string_lossy().starts_with(&prefix)))
        .filter(|p| p.join("metrics.csv").is_file())
        .collect();
    earlier.sort_by_key(|p| fs::metadata(p.join("metrics.csv")).and_then(|m| m.modified()).ok());
    let rate = earlier.iter().rev().find_map(|p| {
        let t = dribble_core::metrics_csv::Table::read(&p.join("metrics.csv")).ok()?;
        let (steps, wall) = (t.column("env_steps")?, t.column("wall_time_s")?);
        let n = steps.len();
        (n >= 5).then_some(())?;
        let r = (steps[n - 1] - steps[0]) / (wall[n - 1] - wall[0]);
        (r.is_finite() && r > 0.0).then(|| (p.clone(), r))
    });
    match rate {
        Some((p, r)) => format!(
            "{steps}: about {:.1} h at the {r:.0} env steps/s of {} on this machine; the progress line's eta is this run's",
            end as f64 / r / 3600.0,
            p.display()
        ),
        None => format!("{steps}; the progress line shows the ETA at this run's rate from its first iterations"),
    }
}

/// Runs `broker train`. Returns the run directory.
pub fn train(args: &TrainArgs) -> Result<PathBuf> {
    let cfg = resolve_config(args)?;
    let run_dir = match &args.resume {
        Some(d) => d.clone(),
        None => {
            let stem = format!("{}-{}", cfg.run.name, timestamp());
            let mut d = args.runs_dir.join(&stem);
            let mut k = 1;
            while d.exists() {
                k += 1;
                d = args.runs_dir.join(format!("{stem}-{k}"));
            }
            fs::create_dir_all(d.join("logs")).with_context(|| format!("create {}", d.display()))?;
            d
        }
    };
    fs::create_dir_all(run_dir.join("logs"))?;
    fs::write(run_dir.join("config.toml"), cfg.to_toml())?;
    // The run id names the shared-memory domain of this process tree only: unique per start
    // (two runs started in the same second, or a resume while a stale tree lingers, never meet)
    // unless `--run-id` fixes it (hosts told the id in advance join it once it starts); a
    // fixed id still in use by live processes is refused below.
    let run_id = match &args.run_id {
        Some(id) => RunId::new(id).map_err(|e| BadInput(format!("--run-id {id:?}: {e}")))?,
        None => RunId::unique(&cfg.run.name),
    };
    let report = dribble_core::run::cleanup_dead_nodes(&run_id)?;
    if report.alive_nodes > 0 {
        return Err(BadInput(format!("run {run_id} is already running ({} live processes)", report.alive_nodes)).into());
    }
    dribble_core::note!("broker: run {} in {} ({} workers)", run_id, run_dir.display(), cfg.run.workers);
    dribble_core::note!("broker: {}", budget_line(&cfg, &args.runs_dir, &run_dir));
    dribble_core::say!("event=run_dir path={} run_id={run_id}", run_dir.display());
    dribble_core::signals::install();
    // The files of runs whose processes are all gone (a broker killed with SIGKILL).
    clean_dead_runs();

    let learner_bin = sibling_binary("learner")?;
    let worker_bin = sibling_binary("sim-worker")?;
    let logs = run_dir.join("logs");
    let config_path = run_dir.join("config.toml");

    let mut children: Vec<Supervised> = Vec::new();
    {
        let (bin, dir, id) = (learner_bin.clone(), run_dir.clone(), run_id.to_string());
        let (out_path, log_path) = (logs.join("learner.out"), logs.join("learner.log"));
        let tee_path = log_path.clone();
        children.push(Supervised::new(
            "learner".into(),
            &run_id,
            log_path,
            Box::new(move || {
                let mut child = die_with_parent(&mut Command::new(&bin))
                    .args(["--run-dir".as_ref(), dir.as_os_str(), "--run-id".as_ref(), id.as_ref()])
                    .stdout(log_file(&out_path)?)
                    .stderr(Stdio::piped())
                    .spawn()?;
                // Tee the learner's progress lines to the terminal and its log.
                let err = child.stderr.take().context("learner stderr")?;
                let mut log = log_file(&tee_path)?;
                let tee = std::thread::spawn(move || {
                    let mut last_error = None;
                    for line in BufReader::new(err).lines().map_while(Result::ok) {
                        let _ = writeln!(log, "{line}");
                        dribble_core::note!("{line}");
                        if is_error_line(&line) {
                            last_error = Some(line.trim().to_owned());
                        }
                    }
                    last_error
                });
                Ok(Spawned { child, tee: Some(tee) })
            }),
        ));
    }
    if cfg.remote.enabled() {
        children.push(remote::learner_gateway_child(&run_dir, &run_id)?);
        dribble_core::note!(
            "broker: taking {} of {} workers from other hosts; on each worker host run:\n  {}",
            cfg.remote.remote_workers,
            cfg.run.workers,
            remote::join_command(&cfg, &run_id)
        );
        dribble_core::say!("event=remote_listening run_id={run_id} endpoint={}", cfg.remote.listen);
    }
    for w in 0..cfg.run.workers - cfg.remote.remote_workers {
        children.push(worker_child(&worker_bin, &config_path, &run_id, w as u32, &logs));
    }
    for c in &mut children {
        c.start()?;
    }

    let (outcome, leftover, stopped) = supervise_to_the_end(&mut children, &cfg.run, &run_id);
    dribble_core::note!(
        "broker: stopped ({}); {}; restarts: {}; hung: {}; shared-memory files left: {leftover}",
        match &outcome {
            Ok(Outcome::Finished) => "training finished".to_owned(),
            Ok(Outcome::Interrupted) => "interrupted".to_owned(),
            Err(e) => format!("error: {e}"),
        },
        stopped.line(),
        children.iter().map(|c| format!("{}={}", c.label, c.restarts)).collect::<Vec<_>>().join(" "),
        children.iter().map(|c| c.hangs).sum::<u32>()
    );
    outcome?;
    Ok(run_dir)
}

enum Outcome {
    Finished,
    Interrupted,
}

/// Supervises `children` under `run`'s rules until the run ends, stops them all and removes what
/// they left (heartbeats, shared memory); returns the outcome and the files still left.
fn supervise_to_the_end(
    children: &mut [Supervised],
    run: &dribble_task::config::run::RunConfig,
    run_id: &RunId,
) -> (Result<Outcome>, usize, Stopped) {
    let rules = Rules {
        hang_timeout: (run.hang_timeout_s > 0.0).then(|| Duration::from_secs_f64(run.hang_timeout_s)),
        crash_loop_exits: run.crash_loop_exits,
        crash_loop_window: Duration::from_secs_f64(run.crash_loop_window_s),
    };
    let outcome = supervise(children, &rules);
    let (leftover, stopped) = stop_and_clean(children, run_id);
    (outcome, leftover, stopped)
}

/// Stops every child and removes what they left (heartbeats, shared memory); returns the
/// number of files still left.
fn stop_and_clean(children: &mut [Supervised], run_id: &RunId) -> (usize, Stopped) {
    let stopped = stop_all(children);
    for c in children.iter() {
        let _ = fs::remove_file(&c.heartbeat);
    }
    (cleanup(run_id), stopped)
}

/// The broker's rules for its children.
struct Rules {
    /// Kill a child whose heartbeat is older than this.
    hang_timeout: Option<Duration>,
    /// Give up after this many alike exits in a row…
    crash_loop_exits: u32,
    /// …within this window.
    crash_loop_window: Duration,
}

/// Kills a running child whose heartbeat is older than `timeout` (or missing for longer than
/// that since its start); the exit is then handled like any other (restart with backoff).
fn kill_if_hung(c: &mut Supervised, timeout: Duration) {
    if c.killed_as_hung {
        return;
    }
    let Some(Spawned { child, .. }) = c.child.as_mut() else { return };
    let age = dribble_core::heartbeat::age(&c.heartbeat).unwrap_or_else(|| c.started.elapsed());
    if age <= timeout || c.started.elapsed() <= timeout {
        return;
    }
    dribble_core::note!("broker: {} hung (no heartbeat for {age:.1?}); killing it", c.label);
    dribble_core::say!("event=hung child={} pid={}", c.label, child.id());
    c.hangs += 1;
    c.killed_as_hung = true;
    let _ = child.kill();
}

fn supervise(children: &mut [Supervised], rules: &Rules) -> Result<Outcome> {
    let mut last_hang_check = Instant::now();
    loop {
        if stop_requested() {
            return Ok(Outcome::Interrupted);
        }
        if let Some(t) = rules.hang_timeout.filter(|_| last_hang_check.elapsed() >= Duration::from_millis(250)) {
            last_hang_check = Instant::now();
            for c in children.iter_mut() {
                kill_if_hung(c, t);
            }
        }
        for c in children.iter_mut() {
            if let Some(when) = c.next_start {
                if Instant::now() >= when {
                    dribble_core::note!("broker: restarting {} (restart {})", c.label, c.restarts);
                    c.start()?;
                }
                continue;
            }
            let Some(spawned) = c.child.as_mut() else { continue };
            let Some(status) = spawned.child.try_wait()? else { continue };
            // The child is gone, so its stderr is at EOF and the tee thread ends.
            let error = c.child.take().and_then(|s| s.tee).and_then(|t| t.join().ok().flatten());
            if stop_requested() {
                return Ok(Outcome::Interrupted);
            }
            if c.primary {
                match status.code() {
                    Some(0) => return Ok(Outcome::Finished),
                    Some(LEARNER_BAD_INPUT) => {
                        return Err(BadInput(format!("the {} refused its input; see {}", c.label, c.log.display())).into())
                    }
                    _ => {}
                }
            }
            let how = describe(status);
            if !c.primary && status.code() == Some(0) {
                // A worker exits 0 only when stopped by a signal; the run's own stop was taken
                // above, so the signal was sent to it alone: restart it, and do not count it
                // toward the crash-loop rule.
                dribble_core::note!("broker: {} stopped by a signal sent to it alone; restarting it", c.label);
                dribble_core::say!("event=exited child={} status=stopped", c.label);
                c.restarts += 1;
                c.next_start = Some(Instant::now() + Duration::from_millis(500));
                continue;
            }
            if let Some(msg) = c.note_exit(&how, error, rules.crash_loop_exits, rules.crash_loop_window) {
                dribble_core::say!("event=crash_loop child={}", c.label);
                anyhow::bail!(msg);
            }
            if c.started.elapsed() > Duration::from_secs(30) {
                c.backoff = Duration::from_millis(500);
            }
            dribble_core::note!("broker: {} exited ({}); restart in {:?}", c.label, how, c.backoff);
            dribble_core::say!("event=exited child={} status={}", c.label, how.replace(' ', "_"));
            c.restarts += 1;
            c.next_start = Some(Instant::now() + c.backoff);
            c.backoff = (c.backoff * 2).min(Duration::from_secs(8));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn describe(status: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => "unknown".into(),
    }
}

/// How long the children get to stop on their own before the broker kills them, s.
pub const STOP_DEADLINE_S: u64 = 10;

/// How a stop ended for the children: how long it took, and whom the broker had to kill.
#[derive(Debug, Default)]
pub struct Stopped {
    took: Duration,
    /// Killed at the deadline (a child that did not stop on its own: a bug).
    deadline: Vec<String>,
    /// Killed because a second signal asked for an immediate stop.
    second_signal: Vec<String>,
}

impl Stopped {
    /// The stop line's part about the children (the stop tests read it).
    #[must_use]
    pub fn line(&self) -> String {
        let took = self.took.as_secs_f64();
        if !self.deadline.is_empty() {
            format!("children killed at the {STOP_DEADLINE_S} s deadline: {} (after {took:.1} s)", self.deadline.join(" "))
        } else if !self.second_signal.is_empty() {
            format!("children killed by a second signal: {} (after {took:.1} s)", self.second_signal.join(" "))
        } else {
            format!("children stopped on their own in {took:.1} s")
        }
    }
}

fn stop_all(children: &mut [Supervised]) -> Stopped {
    for c in children.iter() {
        if let Some(s) = &c.child {
            // SAFETY: kill(2) on our own, not yet reaped child.
            unsafe {
                libc::kill(s.child.id() as i32, libc::SIGINT);
            }
        }
    }
    let deadline = Instant::now() + Duration::from_secs(STOP_DEADLINE_S);
    let mut stopped = Stopped::default();
    // Signals within the first 300 ms of the stop are the same press (a group Ctrl-C reaches
    // the broker and its children; `timeout` passes a signal on to its child and its group);
    // one after that is a second press.
    let (started, mut pressed) = (Instant::now(), None);
    let mut told = false;
    for c in children.iter_mut() {
        if let Some(Spawned { mut child, .. }) = c.child.take() {
            loop {
                if pressed.is_none() && started.elapsed() >= Duration::from_millis(300) {
                    pressed = Some(dribble_core::signals::count());
                }
                // A second Ctrl-C (or SIGTERM) while stopping: stop now.
                let now = pressed.is_some_and(|n| dribble_core::signals::count() > n);
                if now && !std::mem::replace(&mut told, true) {
                    dribble_core::note!(
                        "broker: a second signal: killing the children now (a final checkpoint not yet written is skipped; the newest one on disk stays)"
                    );
                }
                match child.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) if now || Instant::now() > deadline => {
                        let _ = child.kill();
                        let _ = child.wait();
                        let killed = if now { &mut stopped.second_signal } else { &mut stopped.deadline };
                        killed.push(c.label.clone());
                        break;
                    }
                    Ok(None) => std::thread::sleep(Duration::from_millis(20)),
                }
            }
        }
    }
    stopped.took = started.elapsed();
    stopped
}

/// Removes what dead processes of the run left behind; returns the number of files remaining.
fn cleanup(run: &RunId) -> usize {
    let _ = dribble_core::run::cleanup_dead_nodes(run);
    let left = run.leftover_files();
    if !left.is_empty() && dribble_core::run::node_census(run).map(|(a, _)| a == 0).unwrap_or(false) {
        // No process of the run is alive: what is left is garbage (e.g. the global management
        // segment of a run whose last node was killed). Remove files only, then directories.
        for p in &left {
            if p.is_file() {
                let _ = fs::remove_file(p);
            }
        }
        for p in left.iter().rev() {
            if p.is_dir() {
                let _ = fs::remove_dir_all(p);
            }
        }
    }
    run.leftover_files().len()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exits_alike_but_for_a_thread_id_or_an_iteration_count_as_one_crash_loop() {
        let a = "thread 'main' (14786) panicked at library/std/src/io/stdio.rs:1165:9:";
        let b = "thread 'main' (15001) panicked at library/std/src/io/stdio.rs:1165:9:";
        assert_eq!(without_numbers(a), without_numbers(b));
        assert_eq!(without_numbers("write ckpt-00000036.msgpack"), "write ckpt-#.msgpack");
        assert_ne!(without_numbers("error: disk full"), without_numbers("error: bad config"));
    }

    #[test]
    fn every_shipped_config_resolves_with_its_stages() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let args = |name: &str| TrainArgs {
            config: Some(root.join("configs").join(name)),
            name: None,
            workers: None,
            seed: None,
            set: Vec::new(),
            resume: None,
            init: None,
            stage: None,
            runs_dir: PathBuf::from("runs"),
            run_id: None,
        };
        for entry in fs::read_dir(root.join("configs")).expect("configs") {
            let name = entry.expect("entry").file_name().to_string_lossy().into_owned();
            if name.ends_with(".toml") {
                resolve_config(&args(&name)).unwrap_or_else(|e| panic!("configs/{name}: {e:#}"));
            }
        }
        let full = resolve_config(&args("dribble-stage1.toml")).expect("stage 1");
        let s2 = full.curriculum.stage2.as_ref().expect("stage 2 read from dribble-stage2.toml");
        assert_eq!((s2.stage, s2.fov_scale, s2.ball_distance, s2.rewards.ref_joint_pos), (2, 1.0, [0.5, 2.0], 0.0));
        let manual = resolve_config(&args("dribble-stage2.toml")).expect("stage 2");
        assert!(Path::new(&manual.run.init_from).is_absolute() && manual.run.init_from.ends_with("models/dribble-stage1"));
        let noas = resolve_config(&args("ablation-no-active-sensing.toml")).expect("ablation");
        assert!(noas.curriculum.auto_switch && !noas.env.dribble.active_sensing);
        assert!(!noas.curriculum.stage2.as_ref().expect("its stage 2").active_sensing);
        let mut set = args("dribble-stage1.toml");
        set.set = vec!["curriculum.stage2.active_sensing=false".into(), "curriculum.auto_switch=true".into()];
        let c = resolve_config(&set).expect("--set into stage 2");
        assert!(c.curriculum.auto_switch && !c.curriculum.stage2.expect("stage 2").active_sensing && c.env.dribble.active_sensing);
        let single = resolve_config(&args("ablation-single-stage.toml")).expect("ablation");
        assert!(single.run.init_from.is_empty() && single.env.dribble.fov_scale == 1.0);
    }
}
