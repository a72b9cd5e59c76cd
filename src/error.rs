//! The one error type every door reports: an [`ErrorKind`] (mapped exhaustively to an HTTP
//! status in `http::problem` and to a gRPC code in `grpc::status`), a sentence, and the JSON
//! pointer of the offending input.

use serde::Serialize;

use crate::core::{CoreError, CoreErrorKind};

/// What kind of failure an [`ApiError`] is. Adding a kind breaks the build of both
/// transport maps until they say how to report it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// The input is malformed or outside what the operation accepts (400).
    InvalidArgument,
    /// The input is valid but the result cannot be computed or represented (422).
    OutOfRange,
    /// No such resource, or not visible to the caller (404).
    NotFound,
    /// A conflicting resource exists (409), e.g. an idempotency key reused with another body.
    AlreadyExists,
    /// A rate limit or queue is full (429, with Retry-After).
    ResourceExhausted,
    /// The request (body, batch, job) is larger than the configured limit (413).
    PayloadTooLarge,
    /// The body's media type is not accepted (415).
    UnsupportedMediaType,
    /// Missing or wrong credentials (401).
    Unauthenticated,
    /// The service is overloaded or shutting down (503, with Retry-After).
    Unavailable,
    /// The computation exceeded its time budget (504).
    DeadlineExceeded,
    /// The client was too slow sending its request (408).
    RequestTimeout,
    /// The operation does not exist (501 / 404 for unknown routes).
    Unimplemented,
    /// The route exists but not with this HTTP method (405, with `Allow`).
    MethodNotAllowed,
    /// A bug: never caused by input (500).
    Internal,
}

impl ErrorKind {
    /// The machine code in problem details and batch error lines.
    pub fn code(self) -> &'static str {
        match self {
            ErrorKind::InvalidArgument => "invalid_argument",
            ErrorKind::OutOfRange => "out_of_range",
            ErrorKind::NotFound => "not_found",
            ErrorKind::AlreadyExists => "already_exists",
            ErrorKind::ResourceExhausted => "resource_exhausted",
            ErrorKind::PayloadTooLarge => "payload_too_large",
            ErrorKind::UnsupportedMediaType => "unsupported_media_type",
            ErrorKind::Unauthenticated => "unauthenticated",
            ErrorKind::Unavailable => "unavailable",
            ErrorKind::DeadlineExceeded => "deadline_exceeded",
            ErrorKind::RequestTimeout => "request_timeout",
            ErrorKind::Unimplemented => "unimplemented",
            ErrorKind::MethodNotAllowed => "method_not_allowed",
            ErrorKind::Internal => "internal",
        }
    }
}

/// An error as the doors report it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct ApiError {
    /// Kind (decides HTTP status and gRPC code).
    pub kind: ErrorKind,
    /// What is wrong and what would be accepted.
    pub message: String,
    /// JSON pointer of the offending input (e.g. `/system/den`), if any.
    pub field: Option<String>,
    /// Seconds after which a retry makes sense (429 / 503).
    pub retry_after: Option<u64>,
}

/// The serialised form of an error inside batch results: `{"code", "message", "field"}`.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq, utoipa::ToSchema)]
pub struct ErrorBody {
    /// Machine code (see [`ErrorKind::code`]).
    pub code: String,
    /// Human sentence.
    pub message: String,
    /// JSON pointer of the offending input, or null.
    pub field: Option<String>,
    /// The 1-based input line of an NDJSON item whose result cannot carry its `id` (a line
    /// that is not JSON, not an object, too long, or without an id); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line: Option<u64>,
}

impl ApiError {
    /// A new error.
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        ApiError {
            kind,
            message: message.into(),
            field: None,
            retry_after: None,
        }
    }

    /// An invalid-argument error about `field` (a JSON pointer).
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        ApiError {
            kind: ErrorKind::InvalidArgument,
            message: message.into(),
            field: Some(field.into()),
            retry_after: None,
        }
    }

    /// Sets the field pointer.
    pub fn with_field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    /// Prefixes the field pointer (e.g. `/params` for batch lines); an error without a
    /// field gets the prefix itself.
    pub fn under(mut self, prefix: &str) -> Self {
        self.field = Some(match self.field.take() {
            Some(f) => format!("{prefix}{f}"),
            None => prefix.to_string(),
        });
        self
    }

    /// Sets Retry-After seconds.
    pub fn retry_after(mut self, secs: u64) -> Self {
        self.retry_after = Some(secs);
        self
    }

    /// The batch-line form.
    pub fn body(&self) -> ErrorBody {
        ErrorBody {
            code: self.kind.code().to_string(),
            message: self.message.clone(),
            field: self.field.clone(),
            line: None,
        }
    }

    /// Converts a core error concerning the input found at `base` (a JSON pointer of the
    /// argument the core routine was given, used when the core names none).
    pub fn from_core(
        e: CoreError,
        pointer_of: impl Fn(&'static str) -> String,
        base: &str,
    ) -> Self {
        let kind = match e.kind {
            CoreErrorKind::InvalidInput => ErrorKind::InvalidArgument,
            CoreErrorKind::NotComputable => ErrorKind::OutOfRange,
        };
        let mut field = match e.arg {
            Some(a) => pointer_of(a),
            None => base.to_string(),
        };
        if let Some(m) = e.member {
            field.push('/');
            field.push_str(m);
        }
        ApiError {
            kind,
            message: e.message,
            field: Some(field),
            retry_after: None,
        }
    }
}

/// Escapes one JSON-pointer reference token (RFC 6901).
pub fn pointer_token(s: &str) -> String {
    s.replace('~', "~0").replace('/', "~1")
}
