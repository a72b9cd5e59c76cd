//! `POST /v1/batch` with `Content-Type: application/x-ndjson`: one request per line in, one
//! result per line out, in input order, each group streamed as soon as it is computed.
//! A spawned producer reads the body, cuts it into lines (each at most the body limit),
//! computes groups of up to [`GROUP`] lines on the compute pool with [`PIPELINE`] groups in
//! flight, and sends the encoded results through a bounded channel that feeds the
//! response body: memory stays bounded whatever the input length. A malformed line gives
//! an error line; a slow client (no data within the body timeout) ends the stream with an
//! error line.

use std::time::Duration;

use axum::body::Body;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use bytes::Bytes;
use futures_util::StreamExt;
use futures_util::stream::FuturesOrdered;
use tokio::sync::mpsc;

use super::AppState;
use crate::access::{Access, Caller};
use crate::api::batch::BatchResult;
use crate::api::ndjson::{Line, LineSplitter, line_too_long};
use crate::error::{ApiError, ErrorKind};
use crate::service::Service;

/// Lines computed together on the pool.
pub const GROUP: usize = 256;
/// Groups in flight (computing while earlier ones are written).
pub const PIPELINE: usize = 2;

/// The media type of the streamed results.
pub const NDJSON: &str = "application/x-ndjson";

fn error_line(kind: ErrorKind, message: String) -> Bytes {
    encode(&[BatchResult::failed(
        serde_json::Value::Null,
        &ApiError::new(kind, message),
    )])
}

fn encode(results: &[BatchResult]) -> Bytes {
    let mut out = Vec::with_capacity(results.len() * 256);
    for r in results {
        if serde_json::to_writer(&mut out, r).is_ok() {
            out.push(b'\n');
        }
    }
    Bytes::from(out)
}

/// Waits for the caller's item budget (a stream slows to its rate limit), then computes.
async fn compute(
    service: Service,
    access: std::sync::Arc<Access>,
    caller: Caller,
    group: Vec<Line>,
    max_line: usize,
) -> Bytes {
    if let Err(e) = access.wait_for_items(&caller, group.len() as u64).await {
        let failed: Vec<BatchResult> = group
            .iter()
            .map(|_| BatchResult::failed(serde_json::Value::Null, &e))
            .collect();
        return encode(&failed);
    }
    let mut lines = Vec::with_capacity(group.len());
    let mut too_long = Vec::new();
    for (i, l) in group.into_iter().enumerate() {
        match l {
            Line::Item { number, bytes } => lines.push((number, bytes)),
            Line::TooLong { number } => too_long.push((i, number)),
        }
    }
    let mut results = service.lines(lines).await;
    for (i, number) in too_long {
        let r = line_too_long(
            number,
            max_line,
            Some("--max-body-bytes / PULSO_MAX_BODY_BYTES"),
        );
        results.insert(i.min(results.len()), r);
    }
    encode(&results)
}

/// The streaming batch.
pub async fn batch_ndjson(app: AppState, caller: Caller, req: axum::extract::Request) -> Response {
    let max_line = app.http.max_body_bytes;
    let timeout: Duration = app.http.body_timeout;
    let (tx, rx) = mpsc::channel::<Result<Bytes, std::io::Error>>(PIPELINE * 2);
    let service = app.service.clone();
    let access = app.access.clone();
    let mut body = req.into_body().into_data_stream();
    tokio::spawn(async move {
        let mut splitter = Some(LineSplitter::new(max_line));
        let mut pending: Vec<Line> = Vec::new();
        let mut inflight = FuturesOrdered::new();
        let mut done = false;
        loop {
            // hand full groups (or the tail at the end) to the pool
            while pending.len() >= GROUP || (done && !pending.is_empty()) {
                let take = pending.len().min(GROUP);
                let group: Vec<_> = pending.drain(..take).collect();
                inflight.push_back(compute(
                    service.clone(),
                    access.clone(),
                    caller.clone(),
                    group,
                    max_line,
                ));
                if inflight.len() >= PIPELINE {
                    break;
                }
            }
            if inflight.len() >= PIPELINE || (done && pending.is_empty()) {
                match inflight.next().await {
                    Some(bytes) => {
                        if tx.send(Ok(bytes)).await.is_err() {
                            return; // the client went away
                        }
                        continue;
                    }
                    None => return, // everything written
                }
            }
            // read more; flush a partial group when the client pauses
            match tokio::time::timeout(timeout, body.next()).await {
                Err(_) => {
                    while let Some(bytes) = inflight.next().await {
                        let _ = tx.send(Ok(bytes)).await;
                    }
                    let _ = tx
                        .send(Ok(error_line(
                            ErrorKind::RequestTimeout,
                            format!(
                                "no request data for {} s; the stream ends here",
                                timeout.as_secs()
                            ),
                        )))
                        .await;
                    return;
                }
                Ok(Some(Ok(chunk))) => {
                    if let Some(s) = splitter.as_mut() {
                        s.push(&chunk, &mut pending);
                    }
                    if !pending.is_empty() && pending.len() < GROUP && inflight.is_empty() {
                        let group: Vec<_> = std::mem::take(&mut pending);
                        inflight.push_back(compute(
                            service.clone(),
                            access.clone(),
                            caller.clone(),
                            group,
                            max_line,
                        ));
                    }
                }
                Ok(Some(Err(e))) => {
                    while let Some(bytes) = inflight.next().await {
                        let _ = tx.send(Ok(bytes)).await;
                    }
                    let _ = tx
                        .send(Ok(error_line(
                            ErrorKind::InvalidArgument,
                            format!("the request body broke off: {e}"),
                        )))
                        .await;
                    return;
                }
                Ok(None) => {
                    if let Some(s) = splitter.take() {
                        s.finish(&mut pending);
                    }
                    done = true;
                }
            }
        }
    });
    let stream = tokio_stream::wrappers::ReceiverStream::new(rx);
    let mut resp = (StatusCode::OK, Body::from_stream(stream)).into_response();
    resp.headers_mut()
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(NDJSON));
    resp
}
