//! Fluid cases. The fluid solver lands separately; until then a fluid case is refused up front.

use super::{CheckReport, Outcome, RunError};
use crate::cases::fluid::FluidSpec;
use crate::cases::model::Case;
use crate::sph::observer::{CancelToken, Observer};
use std::path::Path;

pub fn check(_case: &Case, _spec: &FluidSpec) -> Result<CheckReport, RunError> {
    Err(RunError::Setup(
        "the fluid solver is not available in this build".to_owned(),
    ))
}

pub fn run(
    _case: &Case,
    _spec: &FluidSpec,
    _dir: &Path,
    _obs: &mut dyn Observer,
    _cancel: &CancelToken,
) -> Result<Outcome, RunError> {
    Err(RunError::Setup(
        "the fluid solver is not available in this build".to_owned(),
    ))
}
