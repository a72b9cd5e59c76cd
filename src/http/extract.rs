//! The request-body extractor of the HTTP door: checks the media type, reads the body
//! within the size limit and the body-read timeout, and answers every failure as problem
//! details (never axum's plain-text rejections).

use std::borrow::Cow;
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

/// The media type of a request, lowercased without parameters (None when absent);
/// borrowed from the header when it is lowercase already (as clients send it).
pub fn media_type(req_headers: &axum::http::HeaderMap) -> Option<Cow<'_, str>> {
    let v = req_headers.get(header::CONTENT_TYPE)?;
    // what nearly every client sends, answered without the checks and the split below
    if v.as_bytes() == b"application/json" {
        return Some(Cow::Borrowed("application/json"));
    }
    let v = v.to_str().ok()?;
    let mt = v.split(';').next().unwrap_or("").trim();
    Some(if mt.bytes().any(|b| b.is_ascii_uppercase()) {
        Cow::Owned(mt.to_ascii_lowercase())
    } else {
        Cow::Borrowed(mt)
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

/// Reads a whole body, at most `max` bytes, within `timeout`. A body that has arrived with
/// its headers (a small request, the common case) is read at the first poll, before any
/// timer is set: the timeout only guards a body still on its way.
pub async fn read_body(req: Request, max: usize, timeout: Duration) -> Result<Bytes, ApiError> {
    let body = Limited::new(req.into_body(), max);
    let mut collecting = std::pin::pin!(body.collect());
    let first = std::future::poll_fn(|cx| {
        std::task::Poll::Ready(std::future::Future::poll(collecting.as_mut(), cx))
    })
    .await;
    let read = match first {
        std::task::Poll::Ready(r) => Ok(r),
        std::task::Poll::Pending => tokio::time::timeout(timeout, collecting).await,
    };
    match read {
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

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::{HeaderMap, HeaderValue};

    fn mt(v: &'static str) -> Option<String> {
        let mut h = HeaderMap::new();
        h.insert(header::CONTENT_TYPE, HeaderValue::from_static(v));
        media_type(&h).map(Cow::into_owned)
    }

    #[test]
    fn media_type_is_lowercased_without_parameters() {
        assert_eq!(mt("application/json").as_deref(), Some("application/json"));
        assert_eq!(
            mt("Application/JSON; charset=utf-8").as_deref(),
            Some("application/json")
        );
        assert_eq!(
            mt(" application/x-ndjson ;q=1").as_deref(),
            Some("application/x-ndjson")
        );
        assert!(is_json(&mt("application/problem+json").unwrap()));
        assert_eq!(media_type(&HeaderMap::new()), None);
    }
}
