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
use bytes::{Bytes, BytesMut};
use futures_util::StreamExt;
use futures_util::stream::FuturesOrdered;
use tokio::sync::mpsc;

use super::AppState;
use crate::access::{Access, Caller};
use crate::api::batch::{BatchResult, is_blank, too_long_line};
use crate::error::{ErrorBody, ErrorKind};
use crate::service::Service;

/// Lines computed together on the pool.
pub const GROUP: usize = 256;
/// Groups in flight (computing while earlier ones are written).
pub const PIPELINE: usize = 2;

/// The media type of the streamed results.
pub const NDJSON: &str = "application/x-ndjson";

fn error_line(kind: ErrorKind, message: String) -> Bytes {
    let r = BatchResult {
        id: serde_json::Value::Null,
        ok: false,
        result: None,
        error: Some(ErrorBody {
            code: kind.code().into(),
            message,
            field: None,
            line: None,
        }),
    };
    let mut v = serde_json::to_vec(&r).unwrap_or_default();
    v.push(b'\n');
    Bytes::from(v)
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

/// A line of the body: its 1-based number and its bytes (`None`: over-long, skipped).
type Numbered = (u64, Option<Vec<u8>>);

/// Splits complete lines off the front of `buf` (over-long ones become `None`), counting
/// every line of the body in `number` (blank ones too).
fn take_lines(
    buf: &mut BytesMut,
    max_line: usize,
    out: &mut Vec<Numbered>,
    skipping: &mut bool,
    number: &mut u64,
) {
    while let Some(i) = buf.iter().position(|&b| b == b'\n') {
        let line = buf.split_to(i + 1);
        *number += 1;
        if *skipping {
            *skipping = false;
            out.push((*number, None));
            continue;
        }
        let body = &line[..i];
        if !is_blank(body) {
            out.push((*number, Some(body.to_vec())));
        }
    }
    if buf.len() > max_line {
        // the current line is already too long: drop its bytes up to the next newline
        buf.clear();
        *skipping = true;
    }
}

/// Waits for the caller's item budget (a stream slows to its rate limit), then computes.
async fn compute(
    service: Service,
    access: std::sync::Arc<Access>,
    caller: Caller,
    group: Vec<Numbered>,
    max_line: usize,
) -> Bytes {
    loop {
        match access.admit_items(&caller, group.len() as u64) {
            Ok(()) => break,
            Err(e) => match e.retry_after {
                Some(s) => tokio::time::sleep(Duration::from_secs(s.min(5))).await,
                None => {
                    let lines: Vec<Bytes> = group
                        .iter()
                        .map(|_| error_line(e.kind, e.message.clone()))
                        .collect();
                    return Bytes::from(lines.concat());
                }
            },
        }
    }
    let mut lines = Vec::with_capacity(group.len());
    let mut too_long = Vec::new();
    for (i, (n, l)) in group.into_iter().enumerate() {
        match l {
            Some(l) => lines.push((n, l)),
            None => too_long.push((i, n)),
        }
    }
    let mut results = service.lines(lines).await;
    for (i, n) in too_long {
        let r = too_long_line(max_line, Some(n));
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
        let mut buf = BytesMut::new();
        let mut skipping = false;
        let mut pending: Vec<Numbered> = Vec::new();
        let mut number: u64 = 0;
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
                    buf.extend_from_slice(&chunk);
                    take_lines(&mut buf, max_line, &mut pending, &mut skipping, &mut number);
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
                    if !buf.is_empty() && !skipping {
                        let last = buf.split().to_vec();
                        if !is_blank(&last) {
                            pending.push((number + 1, Some(last)));
                        }
                    } else if skipping {
                        pending.push((number + 1, None));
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
    resp.extensions_mut().insert(super::problem::Outcome("ok"));
    resp
}
