//! The three tabletop tasks: what each spawns, how it scores a step and what it draws.

mod led;
mod markers;
mod push;
mod wipe;

pub use led::{Led, LedReward, LedView, BUTTON_TRAVEL, LIGHT_OFF, LIGHT_ON};
pub use markers::{MARKER_COUNT, MARKER_RADIUS};
pub use push::{Push, PushReward, PushView, CUBE_HALF, DOT_RADIUS, EDIT_BOX, RED, SUCCESS_RADIUS};
pub use wipe::{
    reward_normalisation, Wipe, WipeReward, WipeView, CONTACT_THRESHOLD, MANY_CONTACTS, MARKER_COLOUR,
    PRESSURE_THRESHOLD_MAX,
};

use std::fmt;
use std::str::FromStr;

use rand::Rng;
use rapier3d::glamx::DVec3;
use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::arm::{Arm, Reach, ToolKind};
use crate::env::EnvConfig;
use crate::error::EnvError;
use crate::layout;
use crate::render::CameraView;
use crate::scene::Scene;

/// Episode length of robosuite's benchmark, 20 Hz control steps.
const BENCHMARK_HORIZON: u32 = 500;

/// Which task an env runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TaskKind {
    /// Push a red cube onto a green dot.
    Push,
    /// Wipe 100 markers off the table.
    Wipe,
    /// Press the button down its travel to turn the light green.
    Led,
}

impl TaskKind {
    /// All tasks.
    pub const ALL: [TaskKind; 3] = [TaskKind::Push, TaskKind::Wipe, TaskKind::Led];

    /// The lower-case name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::Push => "push",
            TaskKind::Wipe => "wipe",
            TaskKind::Led => "led",
        }
    }

    /// Default episode length in 20 Hz control steps: 500 (25 s) for every task, the horizon of
    /// robosuite's benchmark.
    pub fn default_horizon(self) -> u32 {
        BENCHMARK_HORIZON
    }

    /// The camera the paper shows the task through: Push and LED from robosuite's `agentview`,
    /// Wipe from its `sideview`.
    pub fn default_camera(self) -> CameraView {
        match self {
            TaskKind::Wipe => CameraView::Sideview,
            TaskKind::Push | TaskKind::Led => CameraView::Agentview,
        }
    }

    /// Half the table's extent along x and y, metres: robosuite's Wipe table for Wipe
    /// ([`layout::TABLE_HALF`]), its Lift table for Push and LED ([`layout::WIDE_TABLE_HALF`]).
    pub fn table_half(self) -> [f64; 2] {
        match self {
            TaskKind::Wipe => layout::TABLE_HALF,
            TaskKind::Push | TaskKind::Led => layout::WIDE_TABLE_HALF,
        }
    }

    /// The box the tool-centre point starts in (lower, upper corner), metres:
    /// [`layout::START_BOX`] for Wipe, [`layout::GRIPPER_START_BOX`] for Push and LED.
    pub fn start_box(self) -> (DVec3, DVec3) {
        match self {
            TaskKind::Wipe => layout::START_BOX,
            TaskKind::Push | TaskKind::Led => layout::GRIPPER_START_BOX,
        }
    }

    /// The end-effector the task uses.
    pub fn tool(self) -> ToolKind {
        match self {
            TaskKind::Wipe => ToolKind::Pad,
            TaskKind::Push | TaskKind::Led => ToolKind::Gripper,
        }
    }
}

impl fmt::Display for TaskKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TaskKind {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, EnvError> {
        TaskKind::ALL.into_iter().find(|t| t.name() == s).ok_or_else(|| EnvError::UnknownTask(s.to_owned()))
    }
}

/// The true reward of one step, term by term.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "task", rename_all = "lowercase")]
pub enum RewardTerms {
    /// Push's terms.
    Push(PushReward),
    /// Wipe's terms.
    Wipe(WipeReward),
    /// LED's terms.
    Led(LedReward),
}

impl RewardTerms {
    /// The step's reward: the sum of its terms (for Wipe, times robosuite's normalisation).
    pub fn total(&self) -> f32 {
        match self {
            RewardTerms::Push(r) => r.gripper_to_cube + r.cube_to_goal + r.success_bonus,
            RewardTerms::Wipe(r) => r.total(),
            RewardTerms::Led(r) => r.gripper_to_button + r.success_bonus,
        }
    }
}

/// A task's privileged state, for scripted policies' callers and the JSON next to images.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "task", rename_all = "lowercase")]
pub enum TaskView {
    /// Push's cube and dot.
    Push(PushView),
    /// Wipe's markers.
    Wipe(WipeView),
    /// LED's button and light.
    Led(LedView),
}

/// A running task.
#[derive(Clone, Debug)]
pub enum Task {
    /// Push.
    Push(Push),
    /// Wipe.
    Wipe(Wipe),
    /// LED.
    Led(Led),
}

impl Task {
    /// Spawns `config`'s task objects into `world`, whose table top is `table`, for episodes of
    /// `config.horizon` steps seen through `config.camera`.
    pub fn spawn(config: EnvConfig, world: &mut PhysicsWorld, table: ColliderHandle, rng: &mut impl Rng) -> Self {
        match config.task {
            TaskKind::Push => Task::Push(Push::spawn(world, config.camera, rng)),
            TaskKind::Wipe => Task::Wipe(Wipe::spawn(table, config.horizon, rng)),
            TaskKind::Led => Task::Led(Led::spawn(world, rng)),
        }
    }

    /// Starts the per-episode bookkeeping once the arm is in place.
    pub fn begin(&mut self, world: &PhysicsWorld, tcp: DVec3) {
        match self {
            Task::Push(t) => t.begin(world, tcp),
            Task::Wipe(_) => {}
            Task::Led(t) => t.begin(tcp),
        }
    }

    /// Reacts to what stopped the tool in the last physics sub-step.
    pub fn after_substep(&mut self, reach: &Reach) {
        if let Task::Led(t) = self {
            t.after_substep(reach);
        }
    }

    /// Scores the control step that just ended, given the last sub-step's reach and whether a
    /// link touches the table or a joint is at its limit: its reward terms and whether the task
    /// is solved.
    pub fn evaluate(&mut self, world: &PhysicsWorld, arm: &Arm, reach: &Reach, arm_fault: bool) -> (RewardTerms, bool) {
        let tcp = arm.tcp();
        match self {
            Task::Push(t) => {
                let (r, s) = t.evaluate(world, tcp);
                (RewardTerms::Push(r), s)
            }
            Task::Wipe(t) => {
                let (r, s) = t.evaluate(arm, reach, arm_fault);
                (RewardTerms::Wipe(r), s)
            }
            Task::Led(t) => {
                let (r, s) = t.evaluate(tcp);
                (RewardTerms::Led(r), s)
            }
        }
    }

    /// Whether the episode can no longer be solved (Push's cube fell off the table).
    pub fn failed(&self, world: &PhysicsWorld) -> bool {
        match self {
            Task::Push(t) => t.fell_off(world),
            Task::Wipe(_) | Task::Led(_) => false,
        }
    }

    /// Whether an arm–table contact or a joint limit ends the episode (robosuite's Wipe does;
    /// Push and LED only report them).
    pub fn ends_on_arm_fault(&self) -> bool {
        matches!(self, Task::Wipe(_))
    }

    /// Markers wiped so far (0 outside Wipe).
    pub fn markers_wiped(&self) -> u32 {
        match self {
            Task::Wipe(t) => t.wiped_count(),
            Task::Push(_) | Task::Led(_) => 0,
        }
    }

    /// Privileged state.
    pub fn view(&self, world: &PhysicsWorld) -> TaskView {
        match self {
            Task::Push(t) => TaskView::Push(t.view(world)),
            Task::Wipe(t) => TaskView::Wipe(t.view()),
            Task::Led(t) => TaskView::Led(t.view()),
        }
    }

    /// Draws the task's objects; with `goal`, as they are once the task is solved.
    pub fn draw(&self, world: &PhysicsWorld, goal: bool, scene: &mut Scene) {
        match self {
            Task::Push(t) => t.draw(world, goal, scene),
            Task::Wipe(t) => t.draw(goal, scene),
            Task::Led(t) => t.draw(goal, scene),
        }
    }
}
