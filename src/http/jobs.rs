//! `/v1/jobs`: submit (JSON or streamed NDJSON upload, `Idempotency-Key`), status, results
//! (JSON pages or a followed NDJSON stream), cancel, delete. The job logic is in [`crate::jobs`];
//! these handlers only translate.

use std::time::Duration;

use axum::body::Body;
use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, Request, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use futures_util::StreamExt;
use http_body_util::BodyExt;
use sha2::{Digest, Sha256};

use super::AppState;
use super::extract::{is_json, is_ndjson, media_type};
use super::problem::ProblemResponse;
use crate::api::jobs::{check_count, check_idempotency_key, empty, items_from_json};
use crate::api::ndjson::{Line, LineSplitter};
use crate::error::{ApiError, ErrorKind};
use crate::jobs::Jobs;
use crate::jobs::store::now_ms;
use crate::jobs::view::JobView;

/// Results per JSON page by default, and at most.
pub const DEFAULT_PAGE: u64 = 1_000;
/// The largest page (items).
pub const MAX_PAGE: u64 = 10_000;
/// A page stops growing past this many bytes (long step responses are ~40 KB each).
pub const MAX_PAGE_BYTES: usize = 16 * 1024 * 1024;

/// The caller's identity for job ownership: the label of the caller the access check
/// admitted ("" when the service runs without API keys).
pub(super) fn owner(headers_ext: &axum::http::Extensions) -> String {
    headers_ext
        .get::<crate::access::Caller>()
        .map(|c| c.label.clone())
        .unwrap_or_default()
}

fn jobs(app: &AppState) -> Result<&Jobs, ApiError> {
    app.jobs.as_ref().ok_or_else(|| {
        ApiError::new(
            ErrorKind::Unavailable,
            "async jobs are not enabled on this server",
        )
    })
}

fn view_response(status: StatusCode, view: &JobView) -> Response {
    let mut resp = super::json_response(view);
    *resp.status_mut() = status;
    if let Ok(v) = HeaderValue::from_str(&view.links.this) {
        resp.headers_mut().insert(header::LOCATION, v);
    }
    resp
}

/// `POST /v1/jobs`.
pub async fn submit(
    State(app): State<AppState>,
    req: Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "jobs.submit");
    let jobs = jobs(&app)?;
    let cfg = jobs.config().clone();
    let who = owner(req.extensions());
    let key = idempotency_key(req.headers())?;
    let ndjson = match media_type(req.headers()) {
        None => false,
        Some(mt) if is_ndjson(&mt) => true,
        Some(mt) if is_json(&mt) => false,
        Some(mt) => {
            return Err(ApiError::new(
                ErrorKind::UnsupportedMediaType,
                format!(
                    "a job body is JSON (application/json) or NDJSON (application/x-ndjson); got {mt}"
                ),
            )
            .into());
        }
    };
    let (digest, items) = read_upload(
        req,
        ndjson,
        cfg.max_body_bytes,
        cfg.max_items,
        app.http.body_timeout,
    )
    .await?;
    let accepted = jobs.submit(&who, key, digest, items).await?;
    let view = JobView::of(&accepted.job, now_ms());
    let status = if accepted.created {
        StatusCode::ACCEPTED
    } else {
        StatusCode::OK
    };
    Ok(view_response(status, &view))
}

pub(super) fn idempotency_key(h: &HeaderMap) -> Result<Option<String>, ApiError> {
    match h.get("idempotency-key") {
        None => Ok(None),
        Some(v) => {
            let s = v.to_str().map_err(|_| {
                ApiError::new(
                    ErrorKind::InvalidArgument,
                    "the idempotency key must be visible ASCII",
                )
                .with_field("/headers/idempotency-key")
            })?;
            check_idempotency_key(s)?;
            Ok(Some(s.to_string()))
        }
    }
}

/// Reads the upload frame by frame (each within the body timeout), hashing it and, for
/// NDJSON, cutting it into item lines as it arrives.
async fn read_upload(
    req: Request,
    ndjson: bool,
    max_bytes: usize,
    max_items: usize,
    frame_timeout: Duration,
) -> Result<(String, Vec<Vec<u8>>), ApiError> {
    let mut body = req.into_body();
    let mut hasher = Sha256::new();
    let mut seen = 0usize;
    let mut pending: Vec<u8> = Vec::new();
    // NDJSON is cut into lines as it arrives (the whole upload is bounded by max_bytes)
    let mut splitter = ndjson.then(|| LineSplitter::new(usize::MAX));
    let mut lines: Vec<Line> = Vec::new();
    let mut items: Vec<Vec<u8>> = Vec::new();
    let too_large = || {
        ApiError::new(
            ErrorKind::PayloadTooLarge,
            format!(
                "the job body is larger than {max_bytes} bytes (configurable: --max-job-body-bytes / PULSO_MAX_JOB_BODY_BYTES)"
            ),
        )
    };
    loop {
        let frame = match tokio::time::timeout(frame_timeout, body.frame()).await {
            Err(_) => {
                return Err(ApiError::new(
                    ErrorKind::RequestTimeout,
                    format!("the job body stalled for {} s", frame_timeout.as_secs()),
                ));
            }
            Ok(None) => break,
            Ok(Some(Err(e))) => {
                return Err(ApiError::new(
                    ErrorKind::InvalidArgument,
                    format!("the job body could not be read: {e}"),
                ));
            }
            Ok(Some(Ok(f))) => f,
        };
        let Ok(data) = frame.into_data() else {
            continue; // trailers
        };
        seen += data.len();
        if seen > max_bytes {
            return Err(too_large());
        }
        hasher.update(&data);
        match splitter.as_mut() {
            Some(s) => {
                s.push(&data, &mut lines);
                count_items(&mut lines, &mut items, max_items)?;
            }
            None => pending.extend_from_slice(&data),
        }
    }
    let digest: String = hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    if let Some(s) = splitter {
        s.finish(&mut lines);
        count_items(&mut lines, &mut items, max_items)?;
        if items.is_empty() {
            return Err(empty(""));
        }
        Ok((digest, items))
    } else {
        Ok((digest, items_from_json(&pending, max_items)?))
    }
}

/// Moves the lines cut so far into `items`, within the job's item limit.
fn count_items(
    lines: &mut Vec<Line>,
    items: &mut Vec<Vec<u8>>,
    max_items: usize,
) -> Result<(), ApiError> {
    for line in lines.drain(..) {
        if let Line::Item { bytes, .. } = line {
            items.push(bytes);
            check_count(items.len(), max_items, "")?;
        }
    }
    Ok(())
}

/// `GET /v1/jobs/{id}`.
pub async fn get(
    State(app): State<AppState>,
    Path(id): Path<String>,
    req: Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "jobs.get");
    let rec = jobs(&app)?.get(&owner(req.extensions()), &id).await?;
    Ok(super::json_response(&JobView::of(&rec, now_ms())))
}

/// `DELETE /v1/jobs/{id}`: cancels the job if it runs, then deletes it and its results
/// (204; afterwards the job is a 404).
pub async fn delete(
    State(app): State<AppState>,
    Path(id): Path<String>,
    req: Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "jobs.delete");
    jobs(&app)?.delete(&owner(req.extensions()), &id).await?;
    Ok(StatusCode::NO_CONTENT.into_response())
}

/// `POST /v1/jobs/{id}/cancel`: items not started are not run; what was computed is kept
/// (a finished job is left as it is).
pub async fn cancel(
    State(app): State<AppState>,
    Path(id): Path<String>,
    req: Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "jobs.cancel");
    let rec = jobs(&app)?.cancel(&owner(req.extensions()), &id).await?;
    Ok(super::json_response(&JobView::of(&rec, now_ms())))
}

/// The `offset` and `limit` of a results request.
#[derive(Debug, Default, serde::Deserialize)]
pub struct Paging {
    offset: Option<String>,
    limit: Option<String>,
}

fn number(v: Option<&str>, name: &str, default: u64, max: u64) -> Result<u64, ApiError> {
    match v {
        None => Ok(default),
        Some(s) => match s.parse::<u64>() {
            Ok(n) if n <= max => Ok(n),
            _ => Err(ApiError::new(
                ErrorKind::InvalidArgument,
                format!("'{name}' must be a whole number from 0 to {max} (got '{s}')"),
            )
            .with_field(format!("/query/{name}"))),
        },
    }
}

/// `GET /v1/jobs/{id}/results`: a JSON page `{"results": [...], "next_offset"}` or, with
/// `Accept: application/x-ndjson`, every result from `offset` on as it becomes
/// available, until the job is over.
pub async fn results(
    State(app): State<AppState>,
    Path(id): Path<String>,
    paging: Result<Query<Paging>, QueryRejection>,
    req: Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "jobs.results");
    let Query(paging) = paging.map_err(|e| {
        ApiError::new(
            ErrorKind::InvalidArgument,
            format!("the query is not offset=N&limit=N (each at most once): {e}"),
        )
        .with_field("/query")
    })?;
    let jobs = jobs(&app)?.clone();
    let who = owner(req.extensions());
    let offset = number(paging.offset.as_deref(), "offset", 0, u64::MAX >> 1)?;
    let limit = number(paging.limit.as_deref(), "limit", DEFAULT_PAGE, MAX_PAGE)?;
    let wants_ndjson = req
        .headers()
        .get(header::ACCEPT)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|a| {
            a.split(',')
                .any(|m| is_ndjson(m.split(';').next().unwrap_or("").trim()))
        });
    if wants_ndjson {
        // 404 before the stream starts
        jobs.get(&who, &id).await?;
        return Ok(follow(jobs, who, id, offset));
    }
    let (job, mut rows) = jobs.results(&who, &id, offset, limit).await?;
    let mut bytes = 0;
    let fits = rows
        .iter()
        .take_while(|(_, b)| {
            bytes += b.len() + 1;
            bytes <= MAX_PAGE_BYTES
        })
        .count();
    rows.truncate(fits.max(1).min(rows.len()));
    let next = match rows.last() {
        Some((i, _)) => i + 1,
        None if job.status.is_terminal() => offset.saturating_add(limit),
        None => offset,
    };
    let next_offset = if next < job.total {
        serde_json::json!(next)
    } else {
        serde_json::Value::Null
    };
    let mut out = Vec::with_capacity(rows.iter().map(|(_, b)| b.len() + 1).sum::<usize>() + 256);
    out.extend_from_slice(
        format!(
            "{{\"id\":\"{}\",\"status\":\"{}\",\"total\":{},\"completed\":{},\"offset\":{offset},\"limit\":{limit},\"next_offset\":{next_offset},\"results\":[",
            job.id,
            job.status.as_str(),
            job.total,
            job.completed
        )
        .as_bytes(),
    );
    for (k, (_, body)) in rows.iter().enumerate() {
        if k > 0 {
            out.push(b',');
        }
        out.extend_from_slice(body.as_bytes());
    }
    out.extend_from_slice(b"]}");
    Ok((
        StatusCode::OK,
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        out,
    )
        .into_response())
}

/// Rows per page of a results stream: ~10 MB of 1 000-point step results, so that reading
/// the next page from the store overlaps sending this one.
pub const STREAM_PAGE: u64 = 1_000;

/// Streams results from `offset` on as NDJSON ([`Jobs::follow`]); ends when the job is over
/// and everything stored was sent (or the job expired, or the client left). A spawned
/// producer reads the pages into a bounded channel (two pages ahead at most) that feeds the
/// response body.
fn follow(jobs: Jobs, who: String, id: String, offset: u64) -> Response {
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<Bytes, std::io::Error>>(2);
    tokio::spawn(async move {
        let pages = jobs.follow(who, id, offset, STREAM_PAGE, true);
        futures_util::pin_mut!(pages);
        while let Some(page) = pages.next().await {
            let rows = match page {
                Ok(rows) => rows,
                Err(e) => {
                    // the status line is sent: all that is left is to end the stream
                    tracing::warn!(error = %e.message, "a job's result stream ended early");
                    return;
                }
            };
            let mut buf = Vec::with_capacity(rows.iter().map(|(_, b)| b.len() + 1).sum());
            for (_, body) in &rows {
                buf.extend_from_slice(body.as_bytes());
                buf.push(b'\n');
            }
            if tx.send(Ok(Bytes::from(buf))).await.is_err() {
                return; // the client went away
            }
        }
    });
    let stream = tokio_stream::wrappers::ReceiverStream::new(rx);
    let mut resp = (StatusCode::OK, Body::from_stream(stream)).into_response();
    resp.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static(super::stream::NDJSON),
    );
    resp
}
