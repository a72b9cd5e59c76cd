//! The core's error type: what went wrong, in a sentence, and which argument of the
//! operation it concerns (the API layer turns the argument name into a JSON pointer).

use super::linalg::LinalgError;

/// How a core failure should be reported.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CoreErrorKind {
    /// The input is not acceptable for this operation (a 400 / INVALID_ARGUMENT).
    InvalidInput,
    /// The input is valid but the result cannot be represented (overflow, no convergence):
    /// a 422.
    NotComputable,
}

/// A failure of a core routine.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct CoreError {
    /// Kind of failure.
    pub kind: CoreErrorKind,
    /// A sentence saying what is wrong and what would be accepted.
    pub message: String,
    /// Which argument of the operation it concerns (e.g. `"system"`, `"controller"`), and
    /// optionally a member of it (e.g. `"delay"`).
    pub arg: Option<&'static str>,
    /// Member of the argument, if the error is about one.
    pub member: Option<&'static str>,
}

impl CoreError {
    /// An invalid-input error.
    pub fn invalid(message: impl Into<String>) -> Self {
        CoreError {
            kind: CoreErrorKind::InvalidInput,
            message: message.into(),
            arg: None,
            member: None,
        }
    }

    /// A not-computable error.
    pub fn not_computable(message: impl Into<String>) -> Self {
        CoreError {
            kind: CoreErrorKind::NotComputable,
            message: message.into(),
            arg: None,
            member: None,
        }
    }

    /// Names the argument the error concerns, unless one is already named.
    pub fn at(mut self, arg: &'static str) -> Self {
        if self.arg.is_none() {
            self.arg = Some(arg);
        }
        self
    }

    /// Names the member of the argument the error concerns, unless one is already named.
    pub fn member(mut self, member: &'static str) -> Self {
        if self.member.is_none() {
            self.member = Some(member);
        }
        self
    }
}

impl From<LinalgError> for CoreError {
    fn from(e: LinalgError) -> Self {
        CoreError::not_computable(e.to_string())
    }
}
