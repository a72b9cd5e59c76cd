//! The request-body extractor of the HTTP door: checks the media type, reads the body
//! within the size limit and the body-read timeout, and answers every failure as problem
//! details (never axum's plain-text rejections).

use std::time::Duration;

use axum::extract::{FromRequest, Request};
use axum::http::header;
use bytes::Bytes;
use http_body_util::{BodyExt, Limited};

use super::AppState;
use super::problem::ProblemResponse;
use crate::error::{ApiError, ErrorKind};

/// The kind of body a route accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    /// `application/json` (or `+json`); a missing Content-Type is read as JSON.
    Json,
    /// `application/x-ndjson` (one JSON document per line).
    Ndjson,
}

/// The media type of a request, lowercased without parameters (None when absent).
pub fn media_type(req_headers: &axum::http::HeaderMap) -> Option<String> {
    req_headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(|v| {
            v.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        })
}

/// True for `application/json` and `application/*+json`.
pub fn is_json(mt: &str) -> bool {
    mt == "application/json" || (mt.starts_with("application/") && mt.ends_with("+json"))
}

/// True for the NDJSON media types.
pub fn is_ndjson(mt: &str) -> bool {
    matches!(
        mt,
        "application/x-ndjson"
            | "application/ndjson"
            | "application/jsonl"
            | "application/jsonlines"
    )
}

/// A JSON body read within the limits.
pub struct JsonBody(pub Bytes);

impl FromRequest<AppState> for JsonBody {
    type Rejection = ProblemResponse;

    async fn from_request(req: Request, state: &AppState) -> Result<Self, Self::Rejection> {
        if let Some(mt) = media_type(req.headers())
            && !is_json(&mt)
        {
            return Err(ApiError::new(
                ErrorKind::UnsupportedMediaType,
                format!("the body must be JSON: send Content-Type: application/json (got {mt})"),
            )
            .into());
        }
        read_body(req, state.http.max_body_bytes, state.http.body_timeout)
            .await
            .map(JsonBody)
            .map_err(Into::into)
    }
}

/// Reads a whole body, at most `max` bytes, within `timeout`.
pub async fn read_body(req: Request, max: usize, timeout: Duration) -> Result<Bytes, ApiError> {
    let body = Limited::new(req.into_body(), max);
    match tokio::time::timeout(timeout, body.collect()).await {
        Err(_) => Err(ApiError::new(
            ErrorKind::RequestTimeout,
            format!(
                "the request body did not arrive within {} s",
                timeout.as_secs()
            ),
        )),
        Ok(Err(e)) => {
            if e.downcast_ref::<http_body_util::LengthLimitError>()
                .is_some()
            {
                Err(ApiError::new(
                    ErrorKind::PayloadTooLarge,
                    format!(
                        "the body is larger than {max} bytes (configurable: --max-body-bytes / PULSO_MAX_BODY_BYTES)"
                    ),
                ))
            } else {
                Err(ApiError::new(
                    ErrorKind::InvalidArgument,
                    format!("the body could not be read: {e}"),
                ))
            }
        }
        Ok(Ok(c)) => Ok(c.to_bytes()),
    }
}
