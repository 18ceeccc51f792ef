//! One environment: a rapier world with the table, the arm and one task's objects, stepped at
//! 20 Hz by end-effector delta-pose actions relative to where the tool is (as robosuite's
//! OSC_POSE controller takes them), followed compliantly: the tool stops on what it meets and
//! presses.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::{DQuat, DVec3};
use rapier3d::prelude::*;
use serde::Serialize;

use crate::action::{checked_action, ActionMode};
use crate::arm::{self, compliance, Arm, Reach};
use crate::error::EnvError;
use crate::layout;
use crate::render::CameraView;
use crate::scene::Scene;
use crate::task::{RewardTerms, Task, TaskKind, TaskView};
use crate::world;

/// Physics sub-steps per control step (20 Hz control over 5 ms sub-steps).
pub const SUBSTEPS: u32 = 10;

/// What an env runs, how it is driven and seen, and for how long.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvConfig {
    /// The task.
    pub task: TaskKind,
    /// Control steps before an episode is truncated (default: [`TaskKind::default_horizon`]).
    pub horizon: u32,
    /// The camera observations and images are seen through (default:
    /// [`TaskKind::default_camera`], the paper's view of the task). Push's dot follows it.
    pub camera: CameraView,
    /// The action form (default: [`ActionMode::Pose`], robosuite's 6-D OSC_POSE).
    pub action: ActionMode,
}

impl EnvConfig {
    /// The task with its default horizon, camera and action form.
    pub fn new(task: TaskKind) -> Self {
        Self { task, horizon: task.default_horizon(), camera: task.default_camera(), action: ActionMode::default() }
    }

    /// This config seen through `camera`, or through the task's own camera for `None`.
    pub fn seen_through(self, camera: Option<CameraView>) -> Self {
        Self { camera: camera.unwrap_or(self.task.default_camera()), ..self }
    }

    /// This config driven by `action`.
    pub fn driven_by(self, action: ActionMode) -> Self {
        Self { action, ..self }
    }

    /// Components of one action (6 for pose, 3 for position).
    pub fn action_dim(&self) -> usize {
        self.action.dim()
    }

    /// The tool frame's orientation at the start of an episode: Wipe under pose actions starts as
    /// robosuite resets its Wipe, the hand as the home posture holds it
    /// ([`arm::home_orientation`], 0.13 rad from straight down), which puts the wrist as near its
    /// limits as robosuite's; Push, LED and position actions start pointing straight down
    /// ([`arm::DOWN`]; position actions keep the hand there).
    pub fn start_orientation(&self) -> DQuat {
        match (self.task, self.action) {
            (TaskKind::Wipe, ActionMode::Pose) => arm::home_orientation(self.task.tool()),
            _ => arm::DOWN,
        }
    }
}

/// What one control step produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// The step's true reward: the sum of `info.reward_terms` (for Wipe, times robosuite's
    /// normalisation, which the terms carry as `scale`).
    pub reward: f32,
    /// The episode ended before the horizon; `info.end` says why (solved, cube fallen, or for
    /// Wipe an arm–table contact or a joint limit).
    pub terminated: bool,
    /// The horizon was reached without solving the task.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEnd {
    /// The task is solved.
    Solved,
    /// Push's cube left the table.
    CubeFell,
    /// A link other than the tool touched the table (ends Wipe, as in robosuite).
    ArmTableContact,
    /// A joint came within 0.1 rad of its limit (ends Wipe, as in robosuite).
    JointLimit,
    /// The horizon was reached.
    Horizon,
}

/// Per-step details beside the reward.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepInfo {
    /// The task is solved (cube on the dot, all markers wiped, light on).
    pub success: bool,
    /// Why the episode ended at this step; `None` while it goes on.
    pub end: Option<EpisodeEnd>,
    /// A link other than the tool touches the table (reported in every task; ends only Wipe).
    pub arm_table_contact: bool,
    /// A joint is within 0.1 rad of its limit (reported in every task; ends only Wipe).
    pub joint_limit: bool,
    /// The force the tool presses with at the end of the step, newtons.
    pub contact_force: f32,
    /// Markers wiped so far in this episode (Wipe's metric; 0 in other tasks).
    pub markers_wiped: u32,
    /// The true reward, term by term.
    pub reward_terms: RewardTerms,
    /// Control steps taken in this episode, this one included.
    pub episode_steps: u32,
}

/// Privileged state of an env, as written next to collected images.
#[derive(Clone, Debug, Serialize)]
pub struct EnvState {
    /// The task.
    pub task: TaskKind,
    /// The seed the episode was reset with.
    pub seed: u64,
    /// Control steps taken.
    pub episode_steps: u32,
    /// Tool-centre point, metres.
    pub tcp: [f64; 3],
    /// Joint angles, radians.
    pub joints: [f64; 7],
    /// The task's objects.
    pub objects: TaskView,
}

/// One environment.
pub struct Env {
    config: EnvConfig,
    seed: u64,
    world: PhysicsWorld,
    table: ColliderHandle,
    arm: Arm,
    task: Task,
    steps: u32,
}

impl Env {
    /// A fresh episode from `seed`: the arm's start pose and the task's objects are drawn from it.
    pub fn new(config: EnvConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut world, table) = world::with_table(config.task.table_half());
        let (lo, hi) = config.task.start_box();
        let start =
            DVec3::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y), rng.random_range(lo.z..hi.z));
        let arm = Arm::spawn(&mut world, config.task.tool(), start, config.start_orientation());
        let mut task = Task::spawn(config, &mut world, table, &mut rng);
        task.begin(&world, arm.tcp());
        Self { config, seed, world, table, arm, task, steps: 0 }
    }

    /// Starts a new episode from `seed`.
    pub fn reset(&mut self, seed: u64) {
        *self = Env::new(self.config, seed);
    }

    /// Advances one control step: the step's goal is `action[..3] · 5 cm` from where the tool is
    /// (clipped to the workspace) and, in pose mode, the hand's orientation turned by
    /// `action[3..] · 0.5 rad` (axis-angle, world frame); the tool is pulled towards both by the
    /// OSC-like servo over the physics sub-steps, as far as the table and the objects let it. An
    /// action of the wrong length or with a NaN or infinite component is an error and leaves the
    /// env untouched; `env_index` only labels that error.
    pub fn step(&mut self, action: impl AsRef<[f32]>, env_index: usize) -> Result<Transition, EnvError> {
        let command = checked_action(env_index, self.config.action, action.as_ref())?;
        let goal = layout::clamp_to_workspace(self.arm.servo.position + command.translation);
        let turn = DQuat::from_scaled_axis(command.rotation) * self.arm.servo.orientation;
        let dt = f64::from(world::SUBSTEP_SECONDS);
        let mut reach = Reach { tcp: self.arm.servo.position, touched: None, force: 0.0 };
        for _ in 0..SUBSTEPS {
            let desired = self.arm.servo.desired(goal, dt);
            self.arm.servo.turn(turn, dt);
            reach = compliance::reach(&self.world, &self.arm, desired, goal);
            self.arm.servo.advance(reach.tcp, dt);
            self.arm.track(reach.tcp, self.arm.servo.orientation, &mut self.world);
            self.world.step();
            self.task.after_substep(&reach);
        }
        self.arm.target = goal;
        self.steps += 1;
        let arm_table_contact = self.arm.links_touch(&self.world, self.table);
        let joint_limit = self.arm.at_joint_limit();
        let arm_fault = self.task.ends_on_arm_fault() && (arm_table_contact || joint_limit);
        let (terms, success) = self.task.evaluate(&self.world, &self.arm, &reach, arm_fault);
        let end = if success {
            Some(EpisodeEnd::Solved)
        } else if self.task.failed(&self.world) {
            Some(EpisodeEnd::CubeFell)
        } else if arm_fault && arm_table_contact {
            Some(EpisodeEnd::ArmTableContact)
        } else if arm_fault {
            Some(EpisodeEnd::JointLimit)
        } else if self.steps >= self.config.horizon {
            Some(EpisodeEnd::Horizon)
        } else {
            None
        };
        let terminated = end.is_some_and(|e| e != EpisodeEnd::Horizon);
        Ok(Transition {
            reward: terms.total(),
            terminated,
            truncated: end == Some(EpisodeEnd::Horizon),
            info: StepInfo {
                success,
                end,
                arm_table_contact,
                joint_limit,
                contact_force: reach.force as f32,
                markers_wiped: self.task.markers_wiped(),
                reward_terms: terms,
                episode_steps: self.steps,
            },
        })
    }

    /// The scene as it is; with `goal`, as it would be with the task solved (the "real goal").
    pub fn scene(&self, goal: bool) -> Scene {
        let mut scene = Scene::new(self.config.camera);
        world::draw_table(self.config.task.table_half(), &mut scene);
        self.task.draw(&self.world, goal, &mut scene);
        self.arm.draw(&mut scene);
        scene
    }

    /// Privileged state.
    pub fn state(&self) -> EnvState {
        EnvState {
            task: self.config.task,
            seed: self.seed,
            episode_steps: self.steps,
            tcp: self.arm.tcp().to_array(),
            joints: self.arm.q,
            objects: self.task.view(&self.world),
        }
    }

    /// The configuration.
    pub fn config(&self) -> EnvConfig {
        self.config
    }

    /// The running task (for scripted policies and tests).
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The arm (for scripted policies and tests).
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The physics world (for scripted policies and tests).
    pub fn world(&self) -> &PhysicsWorld {
        &self.world
    }
}
