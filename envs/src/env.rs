//! One environment: a rapier world with the table, the arm and one task's objects, stepped at
//! 20 Hz by end-effector delta-position actions.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::DVec3;
use rapier3d::prelude::*;
use serde::Serialize;

use crate::arm::Arm;
use crate::error::EnvError;
use crate::layout;
use crate::scene::Scene;
use crate::task::{RewardTerms, Task, TaskKind, TaskView};
use crate::world;

/// Physics sub-steps per control step (20 Hz control over 5 ms sub-steps).
pub const SUBSTEPS: u32 = 10;
/// Largest end-effector move per control step, metres (an action component of ±1).
pub const MAX_STEP_METRES: f64 = 0.05;

/// What an env runs and for how long.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EnvConfig {
    /// The task.
    pub task: TaskKind,
    /// Control steps before an episode is truncated (default: [`TaskKind::default_horizon`]).
    pub horizon: u32,
}

impl EnvConfig {
    /// The task with its default horizon.
    pub fn new(task: TaskKind) -> Self {
        Self { task, horizon: task.default_horizon() }
    }
}

/// What one control step produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// The step's true reward (the sum of `info.reward_terms`).
    pub reward: f32,
    /// The episode ended: the task was solved, or can no longer be (Push's cube fell off).
    pub terminated: bool,
    /// The horizon was reached without solving the task.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// Per-step details beside the reward.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepInfo {
    /// The task is solved (cube on the dot, all markers wiped, light on).
    pub success: bool,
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
    arm: Arm,
    task: Task,
    steps: u32,
}

/// Checks an action: NaN or infinite components are an error, finite ones are clipped to [-1, 1].
pub fn checked_action(env: usize, action: [f32; 3]) -> Result<[f32; 3], EnvError> {
    if action.iter().all(|a| a.is_finite()) {
        Ok(action.map(|a| a.clamp(-1.0, 1.0)))
    } else {
        Err(EnvError::NonFiniteAction { env, action })
    }
}

impl Env {
    /// A fresh episode from `seed`: the arm's start pose and the task's objects are drawn from it.
    pub fn new(config: EnvConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (mut world, table) = world::with_table();
        let start =
            DVec3::new(rng.random_range(-0.12..0.12), rng.random_range(-0.2..0.2), rng.random_range(0.12..0.22));
        let arm = Arm::spawn(&mut world, config.task.tool(), start);
        let mut task = Task::spawn(config.task, &mut world, table, &mut rng);
        task.begin(&world, arm.tcp());
        Self { config, seed, world, arm, task, steps: 0 }
    }

    /// Starts a new episode from `seed`.
    pub fn reset(&mut self, seed: u64) {
        *self = Env::new(self.config, seed);
    }

    /// Advances one control step: the end-effector target moves by `action · 5 cm` (clipped to
    /// the workspace) and the arm follows it over the physics sub-steps. A NaN or infinite
    /// action is an error and leaves the env untouched; `env_index` only labels that error.
    pub fn step(&mut self, action: [f32; 3], env_index: usize) -> Result<Transition, EnvError> {
        let action = checked_action(env_index, action)?;
        let delta = DVec3::new(action[0].into(), action[1].into(), action[2].into()) * MAX_STEP_METRES;
        let start = self.arm.target;
        let goal = layout::clamp_to_workspace(start + delta, self.arm.tool());
        for s in 1..=SUBSTEPS {
            let waypoint = start.lerp(goal, f64::from(s) / f64::from(SUBSTEPS));
            self.arm.track(waypoint, &mut self.world);
            self.world.step();
            self.task.after_substep(&self.world, &self.arm);
        }
        self.arm.target = goal;
        self.steps += 1;
        let (terms, success) = self.task.evaluate(&self.world, self.arm.tcp());
        let terminated = success || self.task.failed(&self.world);
        Ok(Transition {
            reward: terms.total(),
            terminated,
            truncated: !terminated && self.steps >= self.config.horizon,
            info: StepInfo {
                success,
                markers_wiped: self.task.markers_wiped(),
                reward_terms: terms,
                episode_steps: self.steps,
            },
        })
    }

    /// The scene as it is; with `goal`, as it would be with the task solved (the "real goal").
    pub fn scene(&self, goal: bool) -> Scene {
        let mut scene = Scene::default();
        world::draw_table(&mut scene);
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
