//! The frame of every HTTP request, one tower layer around each route (so the matched
//! route template is known): the request id (`x-request-id`, kept when sent, else a new
//! UUIDv4; answered on every response), the access span and metrics
//! ([`super::observe`]), the access check ([`super::guard::admit`]), and a panic in a
//! handler answered as a 500 problem (the process keeps serving).
//!
//! One hand-written service instead of five stacked layers (tower-http's set/propagate
//! request id and catch-panic, two `from_fn` middlewares): the `from_fn` ones boxed and
//! cloned the inner service and the state on every request, and each layer wrapped the
//! future once more. The order of the old stack is kept: the id is set first, the span
//! wraps the access check and the handler, a caught panic is observed as a 500.

use std::convert::Infallible;
use std::future::Future;
use std::panic::AssertUnwindSafe;
use std::pin::Pin;
use std::task::{Context, Poll};
use std::time::Instant;

use axum::extract::{MatchedPath, Request};
use axum::http::HeaderValue;
use axum::response::Response;
use futures_util::FutureExt;
use tower::{Layer, Service};
use tracing::Instrument;

use super::observe::{UNMATCHED, finish, parse_traceparent, request_span};
use super::{AppState, REQUEST_ID, TRACEPARENT, guard, panic_response};

/// The layer of [`Frame`].
#[derive(Clone)]
pub struct FrameLayer {
    app: AppState,
}

impl FrameLayer {
    /// The frame of the routes of `app`.
    pub fn new(app: AppState) -> FrameLayer {
        FrameLayer { app }
    }
}

impl<S> Layer<S> for FrameLayer {
    type Service = Frame<S>;
    fn layer(&self, inner: S) -> Frame<S> {
        Frame {
            inner,
            app: self.app.clone(),
        }
    }
}

/// The request frame around one route (see the module documentation).
#[derive(Clone)]
pub struct Frame<S> {
    inner: S,
    app: AppState,
}

/// A new UUIDv4 request id as a header value.
fn new_request_id() -> HeaderValue {
    let mut buf = [0u8; uuid::fmt::Hyphenated::LENGTH];
    let text = uuid::Uuid::new_v4().hyphenated().encode_lower(&mut buf);
    // the hyphenated form is 36 ASCII hex digits and hyphens, always a valid value: the
    // nil UUID is only there so that no panic path is left
    HeaderValue::from_str(text)
        .unwrap_or_else(|_| HeaderValue::from_static("00000000-0000-0000-0000-000000000000"))
}

impl<S> Service<Request> for Frame<S>
where
    S: Service<Request, Response = Response, Error = Infallible> + Send + 'static,
    S::Future: Send + 'static,
{
    type Response = Response;
    type Error = Infallible;
    type Future = Pin<Box<dyn Future<Output = Result<Response, Infallible>> + Send>>;

    fn poll_ready(&mut self, cx: &mut Context<'_>) -> Poll<Result<(), Infallible>> {
        self.inner.poll_ready(cx)
    }

    fn call(&mut self, mut req: Request) -> Self::Future {
        let start = Instant::now();
        // (a new id goes into the span and the response, not into the request's headers:
        // no handler reads it there)
        let request_id = match req.headers().get(REQUEST_ID) {
            Some(v) => v.clone(),
            None => new_request_id(),
        };
        let route = req.extensions().get::<MatchedPath>().cloned();
        let trace = req
            .headers()
            .get(TRACEPARENT)
            .and_then(|v| v.to_str().ok())
            .and_then(parse_traceparent);
        let span = request_span(
            req.method(),
            route.as_ref().map_or(UNMATCHED, |m| m.as_str()),
            request_id.to_str().unwrap_or(""),
            trace.as_ref().map_or("", |t| t.0.as_str()),
        );
        // the handler's future is made now (the inner service is ready: poll_ready said
        // so), which spares the clone of the inner service that an async block needs
        let admitted = span.in_scope(|| guard::admit(&self.app, &mut req));
        let handling = admitted.map(|()| {
            let inner = &mut self.inner;
            std::panic::catch_unwind(AssertUnwindSafe(move || inner.call(req)))
        });
        Box::pin(async move {
            let mut resp = match handling {
                Err(refusal) => refusal,
                Ok(Err(panic)) => span.in_scope(|| panic_response(panic)),
                Ok(Ok(future)) => match AssertUnwindSafe(future)
                    .catch_unwind()
                    .instrument(span.clone())
                    .await
                {
                    Ok(Ok(resp)) => resp,
                    Ok(Err(never)) => match never {},
                    Err(panic) => span.in_scope(|| panic_response(panic)),
                },
            };
            let route = route.as_ref().map_or(UNMATCHED, |m| m.as_str());
            finish(&span, route, trace.as_ref(), start, &mut resp);
            resp.headers_mut().entry(REQUEST_ID).or_insert(request_id);
            Ok(resp)
        })
    }
}
