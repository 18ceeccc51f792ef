//! The standard deviation of the exploration noise as a function of agent steps (DrQ-v2's
//! `stddev_schedule`, which train.py evaluates at `global_step`, not at frames), as data rather
//! than a string to parse.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// The exploration standard deviation by agent steps taken.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StdSchedule {
    /// The same value throughout.
    Constant(f32),
    /// From `start` to `end` linearly over `steps` agent steps, then `end` (DrQ-v2's default is
    /// one, [`StdSchedule::default`]).
    Linear {
        /// The value at step 0.
        start: f32,
        /// The value from `steps` on.
        end: f32,
        /// Length of the ramp in agent steps (configs written before steps were counted call it
        /// `frames`).
        #[serde(alias = "frames")]
        steps: u64,
    },
}

/// DrQ-v2's schedule.
impl Default for StdSchedule {
    fn default() -> Self {
        StdSchedule::Linear { start: 1.0, end: 0.1, steps: 500_000 }
    }
}

impl StdSchedule {
    /// The standard deviation after `step` agent steps.
    pub fn at(&self, step: u64) -> f32 {
        match *self {
            StdSchedule::Constant(std) => std,
            StdSchedule::Linear { start, end, steps: span } => {
                let t = if span == 0 { 1.0 } else { (step as f64 / span as f64).min(1.0) };
                (start as f64 + (end as f64 - start as f64) * t) as f32
            }
        }
    }
}

impl fmt::Display for StdSchedule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StdSchedule::Constant(std) => write!(f, "{std}"),
            StdSchedule::Linear { start, end, steps } => write!(f, "linear({start},{end},{steps})"),
        }
    }
}

/// A schedule that did not parse.
#[derive(Debug, thiserror::Error)]
#[error(
    "`{0}` is not a schedule: write a constant such as 0.2, or linear(START,END,STEPS) such as linear(1.0,0.1,500000)"
)]
pub struct ScheduleError(String);

impl FromStr for StdSchedule {
    type Err = ScheduleError;

    fn from_str(text: &str) -> Result<Self, ScheduleError> {
        let error = || ScheduleError(text.to_owned());
        let text = text.trim();
        if let Ok(std) = text.parse::<f32>() {
            return Ok(StdSchedule::Constant(std));
        }
        let inner = text.strip_prefix("linear(").and_then(|t| t.strip_suffix(')')).ok_or_else(error)?;
        let parts: Vec<&str> = inner.split(',').map(str::trim).collect();
        match parts.as_slice() {
            [start, end, steps] => Ok(StdSchedule::Linear {
                start: start.parse().map_err(|_| error())?,
                end: end.parse().map_err(|_| error())?,
                steps: steps.parse().map_err(|_| error())?,
            }),
            _ => Err(error()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_ramp_then_flat_and_round_trips_through_text() {
        let s = StdSchedule::default();
        assert_eq!(s.at(0), 1.0);
        assert!((s.at(250_000) - 0.55).abs() < 1e-6);
        assert!((s.at(2_000_000) - 0.1).abs() < 1e-6);
        assert_eq!(s.to_string().parse::<StdSchedule>().unwrap(), s);
        assert_eq!("0.2".parse::<StdSchedule>().unwrap(), StdSchedule::Constant(0.2));
        assert!("linear(1,2)".parse::<StdSchedule>().is_err());
    }

    /// drqv2's utils.schedule for `linear(init,final,duration)`: mix = clip(step / duration, 0, 1),
    /// (1 - mix) * init + mix * final, evaluated at train.py's `global_step` (agent steps).
    fn drqv2_linear(init: f64, end: f64, duration: f64, step: f64) -> f64 {
        let mix = (step / duration).clamp(0.0, 1.0);
        (1.0 - mix) * init + mix * end
    }

    #[test]
    fn follows_drqv2s_formula_over_agent_steps() {
        let s: StdSchedule = "linear(1.0,0.1,500000)".parse().unwrap();
        // With action repeat 2, frame 500000 is step 250000: halfway, not the end of the ramp.
        for step in [0u64, 1, 1000, 123_457, 250_000, 499_999, 500_000, 750_000] {
            let want = drqv2_linear(1.0, 0.1, 500_000.0, step as f64);
            assert!((s.at(step) as f64 - want).abs() < 1e-6, "step {step}: {} vs {want}", s.at(step));
        }
        assert!((s.at(250_000) - 0.55).abs() < 1e-6);
        let old: StdSchedule = serde_json::from_str(r#"{"linear":{"start":1.0,"end":0.1,"frames":500000}}"#).unwrap();
        assert_eq!(old, s);
    }
}
