//! What a checkpoint holds, as data: the run loop's position ([`RunnerState`]), the scheme's
//! state ([`SchemeState`]) and what each observer needs to carry on ([`Checkpoint::observers`]).
//! The runner assembles one at a step boundary when an observer asks
//! ([`super::observer::Observer::wants_checkpoint`]); writing it to disk is the io layer's
//! business (`crate::io::checkpoint`), so nothing here knows of files.

use super::fluid::FluidState;
use super::heat::HeatState;
use serde::{Deserialize, Serialize};

/// The shared run loop's own state between steps ([`super::runner::run_from`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunnerState {
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// The next snapshot time, s (runs with a `snapshot_interval`).
    pub next_out: Option<f64>,
    /// Δt of the first step, s (Δt-collapse detection).
    pub first_dt: Option<f64>,
    /// The latest steady-state residual, and the first positive one (progress).
    pub residual: f64,
    pub r0: Option<f64>,
    /// Step of the last snapshot delivered.
    pub last_snap_step: u64,
}

/// Where [`super::runner::run_from`] picks up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resume {
    pub state: RunnerState,
    /// Deliver the state as a first snapshot (a continuation into a new results folder; a
    /// resume in the same folder has it already).
    pub first_snapshot: bool,
}

/// A scheme's complete state, by scheme.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SchemeState {
    Fluid(Box<FluidState>),
    Heat(HeatState),
}

impl SchemeState {
    /// "fluid" or "heat", for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            SchemeState::Fluid(_) => "fluid",
            SchemeState::Heat(_) => "heat",
        }
    }
}

/// When a checkpoint is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Moment {
    /// After a step, because an observer's interval has passed.
    Interval,
    /// The run was cancelled: the state it stopped in.
    Cancelled,
    /// The run ended by a stop rule (converged, completed): its end state, from which a later
    /// run may continue.
    End,
}

/// Everything a run needs to continue exactly from a step boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub moment: Moment,
    pub runner: RunnerState,
    pub scheme: SchemeState,
    /// Each observer's own state, by the name it gave ([`super::observer::Observer::save_state`]):
    /// JSON text, so an observer's fields can change without touching the binary format.
    pub observers: Vec<(String, String)>,
}

impl Checkpoint {
    /// The state an observer saved under `name`.
    pub fn observer(&self, name: &str) -> Option<&str> {
        self.observers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s.as_str())
    }
}
