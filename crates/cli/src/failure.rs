//! A failed command: the message printed and the exit code, from each layer's error.

use spacemanip_scenario::error::{self, EXIT_BAD_INPUT, EXIT_OTHER, InputError};
use spacemanip_study::{compare, mc, urdf as urdf_cmd};

/// A failed command: what to print and the exit code.
pub(crate) struct Failure {
    pub(crate) code: i32,
    pub(crate) message: String,
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Self {
            code: EXIT_BAD_INPUT,
            message: format!("error: {e}"),
        }
    }
}

pub(crate) fn urdf_failure(e: urdf_cmd::UrdfCmdError) -> Failure {
    Failure {
        code: EXIT_BAD_INPUT,
        message: format!("error: {e}"),
    }
}

pub(crate) fn run_dir_failure(e: error::RunDirError) -> Failure {
    Failure {
        code: e.code(),
        message: format!("error: {}", e.message()),
    }
}

impl From<mc::McError> for Failure {
    fn from(e: mc::McError) -> Self {
        match e {
            mc::McError::Input(e) => e.into(),
            mc::McError::Other(m) => Self {
                code: EXIT_OTHER,
                message: format!("error: {m}"),
            },
        }
    }
}

impl From<compare::CompareError> for Failure {
    fn from(e: compare::CompareError) -> Self {
        match e {
            compare::CompareError::Input(e) => e.into(),
            compare::CompareError::Other(m) => Self {
                code: EXIT_OTHER,
                message: format!("error: {m}"),
            },
        }
    }
}

/// A command's error: bad input (exit 2) or a message (exit 1).
pub(crate) fn input_or_other(e: Result<InputError, String>) -> Failure {
    match e {
        Ok(input) => input.into(),
        Err(message) => Failure {
            code: EXIT_OTHER,
            message: format!("error: {message}"),
        },
    }
}
