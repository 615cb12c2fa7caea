//! The files a user hands a command (run configurations, scoring settings, parameter sets,
//! jobs, calibration plans and tables), read and checked in one place: a mistake in one names
//! the file and what is wrong with it, and ends the process with exit code 2, as a mistake on
//! the command line does (clap's own), while 1 means the work itself failed.

use gaitfarm_net::connect::ConnectError;
use gaitfarm_protocol::GaitParams;
use gaitfarm_protocol::known_gait::known_gait;
use gaitfarm_scoring::settings::Settings;
use serde::de::DeserializeOwned;
use std::path::Path;
use std::process::ExitCode;

/// A mistake in what the user handed the command.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Reads `path` as JSON of `what` ("a run configuration"); `hint` says where to see a good one.
pub fn read_json<T: DeserializeOwned>(path: &Path, what: &str, hint: &str) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| BadInput(format!("cannot read {what} from {}: {e}", path.display())))?;
    // serde names the field that is unknown, missing or of the wrong type, with its line.
    let value =
        serde_json::from_str(&text).map_err(|e| BadInput(format!("{} is not {what}: {e}{hint}", path.display())))?;
    Ok(value)
}

/// A check of what was read from `path` (a value out of its range, say), as a mistake in it.
pub fn check<T, E: std::fmt::Display>(path: &Path, checked: Result<T, E>) -> anyhow::Result<T> {
    checked.map_err(|e| BadInput(format!("{}: {e}", path.display())).into())
}

/// 2 for a mistake in the user's input (a file of theirs, a zenoh setting), 1 for any other
/// failure.
pub fn exit_code(error: &anyhow::Error) -> ExitCode {
    let bad_input = error.chain().any(|cause| {
        cause.is::<BadInput>() || cause.downcast_ref::<ConnectError>().is_some_and(ConnectError::is_bad_input)
    });
    if bad_input { ExitCode::from(2) } else { ExitCode::FAILURE }
}

/// Reads a parameter set: `default` (the known gait), or a JSON file, validated against the
/// bounds.
pub fn load_params(source: &str) -> anyhow::Result<GaitParams> {
    if source == "default" {
        return Ok(known_gait());
    }
    let path = Path::new(source);
    let hint = ": expected JSON with the fields of Table 1 (x_f, y_f, ... step_frames)";
    let params: GaitParams = read_json(path, "a parameter set", hint)?;
    check(path, params.validate())?;
    Ok(params)
}

/// Reads scoring settings from JSON, or the defaults.
pub fn load_settings(path: Option<&Path>) -> anyhow::Result<Settings> {
    let Some(path) = path else { return Ok(Settings::default()) };
    let settings: Settings = read_json(path, "a settings file", " (gaitfarm eval --print-settings shows one)")?;
    check(path, settings.validate())?;
    Ok(settings)
}
