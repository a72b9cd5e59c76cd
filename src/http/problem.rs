//! RFC 9457 problem details: every error of the HTTP door is `application/problem+json`
//! with the members `type`, `title`, `status`, `detail`, and the extensions `code` and
//! `field` (the JSON pointer of the offending input). The map from [`ErrorKind`] to HTTP
//! status is exhaustive: a new kind breaks the build here.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

use crate::error::{ApiError, ErrorKind};

/// The media type of problem details.
pub const PROBLEM_JSON: &str = "application/problem+json";

/// The HTTP status of an error kind.
#[deny(clippy::wildcard_enum_match_arm)]
pub fn status_of(kind: ErrorKind) -> StatusCode {
    match kind {
        ErrorKind::InvalidArgument => StatusCode::BAD_REQUEST,
        ErrorKind::OutOfRange => StatusCode::UNPROCESSABLE_ENTITY,
        ErrorKind::NotFound => StatusCode::NOT_FOUND,
        ErrorKind::AlreadyExists => StatusCode::CONFLICT,
        ErrorKind::ResourceExhausted => StatusCode::TOO_MANY_REQUESTS,
        ErrorKind::PayloadTooLarge => StatusCode::PAYLOAD_TOO_LARGE,
        ErrorKind::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
        ErrorKind::Unauthenticated => StatusCode::UNAUTHORIZED,
        ErrorKind::Unavailable => StatusCode::SERVICE_UNAVAILABLE,
        ErrorKind::DeadlineExceeded => StatusCode::GATEWAY_TIMEOUT,
        ErrorKind::RequestTimeout => StatusCode::REQUEST_TIMEOUT,
        ErrorKind::Unimplemented => StatusCode::NOT_FOUND,
        ErrorKind::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
        ErrorKind::Internal => StatusCode::INTERNAL_SERVER_ERROR,
    }
}

/// The problem-details body.
#[derive(Debug, Clone, Serialize, serde::Deserialize, utoipa::ToSchema)]
pub struct Problem {
    /// A URI naming the problem type.
    #[serde(rename = "type")]
    pub problem_type: String,
    /// Short summary of the problem type.
    pub title: String,
    /// The HTTP status.
    pub status: u16,
    /// What went wrong and what would be accepted.
    pub detail: String,
    /// Machine code (`invalid_argument`, `out_of_range`, `not_found`, ...).
    pub code: String,
    /// JSON pointer of the offending input, or null.
    pub field: Option<String>,
}

impl Problem {
    /// The problem of an error.
    pub fn of(e: &ApiError) -> Problem {
        let status = status_of(e.kind);
        Problem {
            problem_type: format!("https://pulso.dev/problems/{}", e.kind.code()),
            title: status.canonical_reason().unwrap_or("Error").to_string(),
            status: status.as_u16(),
            detail: e.message.clone(),
            code: e.kind.code().to_string(),
            field: e.field.clone(),
        }
    }
}

/// An [`ApiError`] as an HTTP response.
pub struct ProblemResponse(pub ApiError);

impl From<ApiError> for ProblemResponse {
    fn from(e: ApiError) -> Self {
        ProblemResponse(e)
    }
}

impl IntoResponse for ProblemResponse {
    fn into_response(self) -> Response {
        let e = self.0;
        let problem = Problem::of(&e);
        let body = serde_json::to_vec(&problem).unwrap_or_else(|_| b"{}".to_vec());
        let mut resp = (status_of(e.kind), body).into_response();
        resp.headers_mut()
            .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
        if let Some(s) = e.retry_after
            && let Ok(v) = HeaderValue::from_str(&s.to_string())
        {
            resp.headers_mut().insert(header::RETRY_AFTER, v);
        }
        // the outcome for the access span and metrics
        resp.extensions_mut().insert(Outcome(e.kind.code()));
        resp
    }
}

/// The outcome of a failed request (its error code), left in the response extensions for
/// the middleware. A response below 400 carries none: its outcome is "ok" (an extension
/// map is two allocations per request, and every success paid them for a constant).
#[derive(Clone, Copy, Debug)]
pub struct Outcome(pub &'static str);
