//! The task table: every training task, with what the rest of the system must know of it — its
//! observation, critic-observation and action sizes and its reward-term names. They decide the
//! rollout chunk's layout, which the learner and the workers must agree on without the learner
//! linking the simulator, so they live here; the env of each task (in `sim-worker/src/`) takes
//! its sizes from its entry, and `sim-worker/src/worker.rs::make_env` has one arm per variant.
//!
//! Adding a task: a variant of [`TaskKind`] and its [`TaskSpec`] below; the compiler then asks
//! for the env's arm in `make_env`.

use serde::{Deserialize, Serialize};

/// Which task a run trains (`env.kind` in the config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Gymnasium's Pendulum-v1 dynamics (`sim-worker/src/pendulum.rs`): the pipeline check.
    #[default]
    Pendulum,
    /// Keep the Booster T1 upright under randomization and pushes (`sim-worker/src/t1_stand.rs`).
    T1Stand,
    /// The paper's dribbling task on the T1: ball-velocity commands, the virtual head camera,
    /// a gait clock, chasing the ball (`sim-worker/src/dribble/`; stage by config).
    Dribble,
}

/// One block of an observation vector: `width` values of `name`, each multiplied by `scale`.
/// A task's observation is its terms in order; the env writes it through [`ObsWriter`], which
/// refuses any other order or width, and `assets/observations/<task>.toml` is the same table for
/// other languages (the MuJoCo sim2sim script, the robot side of deployment), checked by a test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObsTerm {
    /// What the values are (see the task's env for their definition).
    pub name: &'static str,
    /// How many values.
    pub width: usize,
    /// Multiplier applied to the raw values.
    pub scale: f32,
    /// Frame and units of the raw values.
    pub meaning: &'static str,
}

const fn term(name: &'static str, width: usize, scale: f32, meaning: &'static str) -> ObsTerm {
    ObsTerm { name, width, scale, meaning }
}

/// The sum of the widths of `terms`.
#[must_use]
pub const fn width_of(terms: &[ObsTerm]) -> usize {
    let (mut i, mut n) = (0, 0);
    while i < terms.len() {
        n += terms[i].width;
        i += 1;
    }
    n
}

/// How a policy's action becomes the command the env applies: `scale · clamp(a, ±clip)`, added
/// to the robot's default pose for the robot tasks (a joint target, rad), the torque itself for
/// the pendulum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ActionMap {
    /// Multiplier after clipping.
    pub scale: f32,
    /// Actions are clipped to ±this first (clipped entries are counted).
    pub clip: f32,
}

/// What a task exposes to the learner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpec {
    /// The config name (`env.kind`).
    pub name: &'static str,
    /// Actor observation width.
    pub obs: usize,
    /// Critic observation width.
    pub critic_obs: usize,
    /// Action width.
    pub act: usize,
    /// Names of the reward terms the task reports (logged as `rewards/<name>`).
    pub reward_terms: &'static [&'static str],
    /// True when the task simulates a robot from `env.robot`.
    pub uses_robot: bool,
    /// The actor's observation, term by term (widths add up to `obs`).
    pub actor_terms: &'static [ObsTerm],
    /// What the critic sees after the actor's observation (widths add up to `critic_obs − obs`).
    pub privileged_terms: &'static [ObsTerm],
    /// Action → command.
    pub action: ActionMap,
    /// Per-episode statistics the task reports when an episode ends (logged as
    /// `episode/<name>`, the mean over the episodes that ended in an iteration).
    pub episode_metrics: &'static [&'static str],
}

const PENDULUM_OBS: &[ObsTerm] = &[
    term("cos_theta", 1, 1.0, "cos of the angle from upright"),
    term("sin_theta", 1, 1.0, "sin of the angle"),
    term("theta_dot", 1, 1.0, "angular velocity, rad/s"),
];

/// Pendulum-v1: observation (cos θ, sin θ, θ̇), the same for the critic, one torque.
pub const PENDULUM: TaskSpec = TaskSpec {
    name: "pendulum",
    obs: width_of(PENDULUM_OBS),
    critic_obs: width_of(PENDULUM_OBS),
    act: 1,
    reward_terms: &["angle", "velocity", "torque"],
    uses_robot: false,
    actor_terms: PENDULUM_OBS,
    privileged_terms: &[],
    action: ActionMap { scale: 1.0, clip: 2.0 },
    episode_metrics: &[],
};

/// Joints of the T1 the stand task drives: 12 leg + 2 head.
const T1_JOINTS: usize = 14;

const T1_STAND_ACTOR: &[ObsTerm] = &[
    term("gravity", 3, 1.0, "unit gravity vector in the base (trunk) frame"),
    term("base_angvel", 3, 1.0, "base angular velocity in the base frame, rad/s"),
    term("joint_pos", T1_JOINTS, 1.0, "q minus the robot config's default_pose, rad, robot config joint order"),
    term("joint_vel", T1_JOINTS, 0.1, "joint velocities, rad/s"),
    term("last_action", T1_JOINTS, 1.0, "the previous policy action, unclipped, 0 after a reset"),
];
const T1_STAND_PRIVILEGED: &[ObsTerm] = &[
    term("base_linvel", 3, 1.0, "base linear velocity in the base frame, m/s"),
    term("base_height", 1, 1.0, "base height above the world origin, m"),
    term("foot_contact", 2, 1.0, "1 when the foot touches the ground, robot config feet order"),
    term("foot_force", 2, 1.0, "vertical ground force on each foot over the robot's weight"),
];

/// T1 stand: actor 6 + 3 × 14 (gravity, angular velocity, q, q̇, last action); the critic adds
/// 8 privileged values (base velocity, height, foot contacts and forces).
pub const T1_STAND: TaskSpec = TaskSpec {
    name: "t1-stand",
    obs: width_of(T1_STAND_ACTOR),
    critic_obs: width_of(T1_STAND_ACTOR) + width_of(T1_STAND_PRIVILEGED),
    act: T1_JOINTS,
    reward_terms: &["alive", "upright", "height", "joint_velocity", "action_rate", "torque"],
    uses_robot: true,
    actor_terms: T1_STAND_ACTOR,
    privileged_terms: T1_STAND_PRIVILEGED,
    action: ActionMap { scale: 1.0, clip: 1.0 },
    episode_metrics: &[],
};

/// Writes the T1 stand actor's observation (`T1_STAND.actor_terms`) into `out`: gravity and
/// angular velocity in the base frame, joints relative to the default pose, the last action.
pub fn write_stand_actor_obs(
    gravity: [f32; 3],
    base_angvel: [f32; 3],
    joint_pos_rel: &[f32],
    joint_vel: &[f32],
    last_action: &[f32],
    out: &mut [f32],
) {
    let mut w = ObsWriter::new(out, T1_STAND.actor_terms);
    w.put("gravity", gravity);
    w.put("base_angvel", base_angvel);
    w.put("joint_pos", joint_pos_rel.iter().copied());
    w.put("joint_vel", joint_vel.iter().copied());
    w.put("last_action", last_action.iter().copied());
    w.finish();
}

/// Steps of ball-position history the dribbling actor sees: 0.3 s at 50 Hz (the paper's).
pub const BALL_HISTORY: usize = 15;

/// The dribbling actor's terms for a robot of `joints` actuated joints (the T1's 14, 12 for a
/// legs-only robot such as the G1): the widths follow the robot, the order and scales do not.
const fn dribble_actor(joints: usize) -> [ObsTerm; 11] {
    [
        term("command", 2, 1.0, "target ball velocity (vx, vy): a world-frame command turned into the heading frame (base yaw only), m/s"),
        term("joint_pos", joints, 1.0, "q minus the robot config's default_pose, rad, robot config joint order"),
        term("joint_vel", joints, 0.1, "joint velocities, rad/s"),
        term("base_euler", 3, 1.0, "base yaw, roll, pitch (ZYX Euler angles), rad, yaw in [-pi, pi]"),
        term("base_angvel", 3, 0.25, "base angular velocity in the base frame, rad/s (our addition)"),
        term(
            "ball_position",
            2,
            0.2,
            "perceived ball (x, y) in the heading frame at detection (or now: `env.dribble.ball_frame`; base yaw only, origin under the base), m; held out of view",
        ),
        term("ball_in_view", 1, 1.0, "1 while the camera delivers detections of the ball, else 0"),
        term(
            "ball_history",
            2 * BALL_HISTORY,
            0.2,
            "perceived ball (x, y) of the last 15 policy steps (0.3 s), oldest first, heading frame at detection (or now: `env.dribble.ball_frame`), m",
        ),
        term("clock", 2, 1.0, "sin and -sin of the gait phase (the paper's clock)"),
        term("clock_cos", 1, 1.0, "cos of the gait phase (ours: tells the rising half-wave from the falling one)"),
        term("last_action", joints, 1.0, "the previous policy action, unclipped, 0 after a reset"),
    ]
}

const fn dribble_privileged(joints: usize) -> [ObsTerm; 14] {
    [
        term("ball_position_true", 2, 0.2, "true ball (x, y) in the heading frame, m"),
        term("ball_velocity_true", 2, 1.0, "true ball velocity (x, y) in the heading frame, m/s"),
        term("ball_in_view_true", 1, 1.0, "1 when the ball is inside the camera's view now (no latency)"),
        term("base_linvel", 3, 1.0, "base linear velocity in the base frame, m/s"),
        term("base_height", 1, 1.0, "base height above the terrain's nominal surface, m"),
        term("foot_contact", 2, 1.0, "1 when the foot touches the ground, robot config feet order"),
        term("friction", 1, 1.0, "drawn ground and robot friction"),
        term("base_mass_delta", 1, 0.5, "drawn added base mass, kg"),
        term("base_com_offset", 3, 10.0, "drawn base CoM offset, m"),
        term("kp_scale", joints, 1.0, "drawn Kp multiplier per joint"),
        term("kd_scale", joints, 1.0, "drawn Kd multiplier per joint"),
        term("delay", 1, 50.0, "drawn actuation delay, s"),
        term("ball_rolling_resistance", 1, 5.0, "drawn ball rolling-resistance coefficient μ_r"),
        term("ball_ground_drag", 1, 5.0, "drawn ball ground drag c (F = −c·|v|·v), N·s²/m²"),
    ]
}

const fn dribble_spec(actor: &'static [ObsTerm], privileged: &'static [ObsTerm], joints: usize) -> TaskSpec {
    TaskSpec {
        name: "dribble",
        obs: width_of(actor),
        critic_obs: width_of(actor) + width_of(privileged),
        act: joints,
        reward_terms: DRIBBLE_REWARD_TERMS,
        uses_robot: true,
        actor_terms: actor,
        privileged_terms: privileged,
        action: ActionMap { scale: 0.4, clip: 1.0 },
        episode_metrics: &[
            "ball_distance_end",
            "reached",
            "in_view_fraction",
            "fell",
            "speed_to_ball",
            "seconds",
            "ball_distance_start",
            "ball_lost",
            "ball_velocity_error",
            "turn_completed",
            "turn_error",
            "turn_sign",
        ],
    }
}

const DRIBBLE_ACTOR: &[ObsTerm] = &dribble_actor(T1_JOINTS);
const DRIBBLE_PRIVILEGED: &[ObsTerm] = &dribble_privileged(T1_JOINTS);
const DRIBBLE_12_ACTOR: &[ObsTerm] = &dribble_actor(12);
const DRIBBLE_12_PRIVILEGED: &[ObsTerm] = &dribble_privileged(12);

/// The dribbling task on the T1 (both stages; weights and curriculum from the config): actor
/// 86 values (the paper's list plus base angular velocity and the clock's cosine), critic 133.
pub const DRIBBLE: TaskSpec = dribble_spec(DRIBBLE_ACTOR, DRIBBLE_PRIVILEGED, T1_JOINTS);

/// The dribbling task on a robot of 12 actuated joints and no head joints (the G1's legs, the
/// paper's §IV-C): actor 80, critic 123.
pub const DRIBBLE_12: TaskSpec = dribble_spec(DRIBBLE_12_ACTOR, DRIBBLE_12_PRIVILEGED, 12);

/// The robots [`dribble_for_joints`] has tables for, as error messages say it.
pub const DRIBBLE_ROBOTS: &str = "a robot of 14 joints (the T1: 12 legs, 2 head) or 12 (legs only, e.g. assets/g1/robot.toml)";

/// The dribbling table for a robot of `joints` actuated joints, if there is one (14: the T1,
/// 12: legs only). Adding a size is one line here, one pair of constants above and a word in
/// [`DRIBBLE_ROBOTS`].
#[must_use]
pub const fn dribble_for_joints(joints: usize) -> Option<TaskSpec> {
    match joints {
        T1_JOINTS => Some(DRIBBLE),
        12 => Some(DRIBBLE_12),
        _ => None,
    }
}

/// The dribbling task's reward terms, in the order of `dribble::RewardWeights`' fields.
pub const DRIBBLE_REWARD_TERMS: &[&str] = &[
    "ref_joint_pos",
    "orientation",
    "contact_pattern",
    "base_height",
    "action_rate",
    "torques",
    "joint_limits",
    "feet_distance",
    "ball_distance",
    "approach_velocity",
    "ball_heading",
    "ball_in_view",
    "ball_centered",
    "ball_velocity",
    "ball_velocity_projected",
    "ball_speed",
    "behind_ball",
    "robot_velocity",
    "ball_progress",
    "ball_close",
    "ball_direction",
    "ball_touch",
    "ball_front",
    "foot_push",
    "base_velocity",
    "script_velocity",
    "ball_lateral",
    "turn_window",
    "ang_vel_xy",
    "ball_step",
];

/// Writes an observation term by term in the order of its table, scaling each value; panics
/// on a term out of order or of the wrong width (a bug in the env, caught by its tests).
#[derive(Debug)]
pub struct ObsWriter<'a> {
    out: &'a mut [f32],
    terms: &'static [ObsTerm],
    next: usize,
    at: usize,
}

impl<'a> ObsWriter<'a> {
    /// Writes `terms` into `out` (whose length is their total width).
    pub fn new(out: &'a mut [f32], terms: &'static [ObsTerm]) -> Self {
        assert_eq!(out.len(), width_of(terms), "observation buffer of {} for terms of width {}", out.len(), width_of(terms));
        Self { out, terms, next: 0, at: 0 }
    }

    /// The next term, `name`, from its raw `values`.
    pub fn put(&mut self, name: &str, values: impl IntoIterator<Item = f32>) {
        let t = self.terms.get(self.next).unwrap_or_else(|| panic!("observation term {name:?} after the last term"));
        assert_eq!(t.name, name, "observation term {} expected, {name:?} written", t.name);
        let mut n = 0;
        for v in values {
            assert!(n < t.width, "observation term {name}: more than {} values", t.width);
            self.out[self.at + n] = t.scale * v;
            n += 1;
        }
        assert_eq!(n, t.width, "observation term {name}: {n} values, {} expected", t.width);
        self.at += n;
        self.next += 1;
    }

    /// Checks every term was written.
    pub fn finish(self) {
        assert_eq!(self.next, self.terms.len(), "observation: {} of {} terms written", self.next, self.terms.len());
    }
}

/// Every task, in the order of [`TaskKind`].
pub const ALL_TASKS: [TaskSpec; 3] = [PENDULUM, T1_STAND, DRIBBLE];

/// The observation tables of every task as Markdown: what `docs/OBSERVATIONS.md` holds (each
/// term with its offset, width, scale and meaning; the critic's privileged terms after the
/// actor's).
#[must_use]
pub fn observations_markdown() -> String {
    use std::fmt::Write as _;
    let mut out = String::from(
        "# Observations\n\nGenerated from the task table, `task/src/spec.rs` (`cargo test -p dribble-task` checks this file; \
         `DRIBBLE_WRITE_OBS_TABLES=1` rewrites it). Each value is the raw quantity times the scale; the critic sees the \
         actor's observation followed by the privileged terms. `assets/observations/<task>.toml` is the same table for \
         other languages.\n",
    );
    for spec in ALL_TASKS {
        let _ = write!(
            out,
            "\n## `{}`: actor {}, critic {}, actions {} (scale {}, clip ±{})\n\n| part | offset | term | width | scale | meaning |\n|---|---|---|---|---|---|\n",
            spec.name, spec.obs, spec.critic_obs, spec.act, spec.action.scale, spec.action.clip
        );
        let mut offset = 0;
        for (part, terms) in [("actor", spec.actor_terms), ("privileged", spec.privileged_terms)] {
            for t in terms {
                let _ = writeln!(out, "| {part} | {offset} | `{}` | {} | {} | {} |", t.name, t.width, t.scale, t.meaning);
                offset += t.width;
            }
        }
    }
    out
}

/// The observation tables of a task as TOML (`[[actor]]` and `[[privileged]]` arrays of
/// tables): what `assets/observations/<task>.toml` holds.
#[must_use]
pub fn observation_table_toml(spec: &TaskSpec) -> String {
    #[derive(Serialize)]
    struct Table<'a> {
        task: &'a str,
        obs: usize,
        critic_obs: usize,
        act: usize,
        action: ActionMap,
        actor: &'a [ObsTerm],
        privileged: &'a [ObsTerm],
    }
    let t = Table {
        task: spec.name,
        obs: spec.obs,
        critic_obs: spec.critic_obs,
        act: spec.act,
        action: spec.action,
        actor: spec.actor_terms,
        privileged: spec.privileged_terms,
    };
    let body = toml::to_string(&t).expect("the observation table serialises");
    format!("# Generated from task/src/spec.rs ({}); `cargo test -p dribble-task` checks it. Do not edit by hand.\n{body}", spec.name)
}

impl TaskSpec {
    /// The chunk layout of `n_steps` steps of `n_envs` envs of this task.
    #[must_use]
    pub const fn layout(&self, n_steps: usize, n_envs: usize) -> dribble_core::rollout::RolloutLayout {
        dribble_core::rollout::RolloutLayout {
            n_steps,
            n_envs,
            obs_dim: self.obs,
            critic_obs_dim: self.critic_obs,
            act_dim: self.act,
            n_reward_terms: self.reward_terms.len(),
            n_episode_metrics: self.episode_metrics.len(),
        }
    }
}

impl TaskKind {
    /// The task's sizes and reward terms.
    #[must_use]
    pub const fn spec(self) -> TaskSpec {
        // ALL_TASKS lists the same specs in this order.
        match self {
            TaskKind::Pendulum => PENDULUM,
            TaskKind::T1Stand => T1_STAND,
            TaskKind::Dribble => DRIBBLE,
        }
    }
}

impl TaskKind {
    /// The task's table for a robot of `joints` actuated joints: the dribbling task's widths
    /// follow the robot ([`dribble_for_joints`]); the other tasks have one size. `None` when
    /// the task has no table of that size.
    #[must_use]
    pub const fn spec_for_joints(self, joints: usize) -> Option<TaskSpec> {
        match self {
            TaskKind::Dribble => dribble_for_joints(joints),
            TaskKind::T1Stand if joints == T1_JOINTS => Some(T1_STAND),
            TaskKind::T1Stand => None,
            TaskKind::Pendulum => Some(PENDULUM),
        }
    }
}

impl std::fmt::Display for TaskKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.spec().name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_names_are_the_serde_names() {
        let kinds = [TaskKind::Pendulum, TaskKind::T1Stand, TaskKind::Dribble];
        for k in kinds {
            let text = toml::to_string(&std::collections::BTreeMap::from([("k", k)])).expect("toml");
            assert_eq!(text.trim(), format!("k = \"{}\"", k.spec().name));
        }
        assert_eq!(kinds.map(TaskKind::spec), ALL_TASKS);
    }

    #[test]
    fn the_committed_observation_tables_are_the_code_s() {
        // Set DRIBBLE_WRITE_OBS_TABLES=1 to rewrite them after changing a table.
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/observations");
        let doc = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/OBSERVATIONS.md");
        if std::env::var_os("DRIBBLE_WRITE_OBS_TABLES").is_some() {
            std::fs::write(&doc, observations_markdown()).expect("write");
        }
        let have = std::fs::read_to_string(&doc).unwrap_or_default();
        assert_eq!(have, observations_markdown(), "{} differs from task/src/spec.rs; rerun with DRIBBLE_WRITE_OBS_TABLES=1", doc.display());
        for spec in ALL_TASKS {
            let path = dir.join(format!("{}.toml", spec.name));
            let want = observation_table_toml(&spec);
            if std::env::var_os("DRIBBLE_WRITE_OBS_TABLES").is_some() {
                std::fs::create_dir_all(&dir).expect("mkdir");
                std::fs::write(&path, &want).expect("write");
            }
            let have = std::fs::read_to_string(&path).unwrap_or_default();
            assert_eq!(have, want, "{} differs from task/src/spec.rs; rerun with DRIBBLE_WRITE_OBS_TABLES=1", path.display());
            let parsed: toml::Value = toml::from_str(&have).expect("parses");
            let actor = parsed["actor"].as_array().expect("actor terms");
            let width: i64 = actor.iter().map(|t| t["width"].as_integer().expect("width")).sum();
            assert_eq!(width as usize, spec.obs);
        }
    }

    #[test]
    fn an_observation_is_written_in_table_order_and_scaled() {
        let mut out = [0.0; 3];
        let mut w = ObsWriter::new(&mut out, PENDULUM_OBS);
        w.put("cos_theta", [1.0]);
        w.put("sin_theta", [0.5]);
        w.put("theta_dot", [2.0]);
        w.finish();
        assert_eq!(out, [1.0, 0.5, 2.0]);
        let r = std::panic::catch_unwind(|| {
            let mut out = [0.0; 3];
            ObsWriter::new(&mut out, PENDULUM_OBS).put("sin_theta", [0.0]);
        });
        assert!(r.is_err(), "a term out of order is refused");
        assert_eq!(T1_STAND.obs, 48);
        assert_eq!(T1_STAND.critic_obs, 56);
    }
}
