//! What an operation of the contract is: a request type, a response type, the routine that
//! computes one from the other, and the a-priori facts the service needs before running it
//! (is it certainly cheap? what goes into the span?).
//!
//! Adding an operation `foo`:
//! 1. `src/api/foo.rs`: `FooRequest`, `FooResponse` (serde + utoipa), validation, and
//!    `pub struct Foo; impl Operation for Foo { ... }`;
//! 2. `proto/pulso.proto`: `rpc Foo(FooRequest) returns (FooResponse)` and the messages, with
//!    their conversions in `src/grpc/convert.rs`;
//! 3. one line in [`crate::api::registry`]'s table.
//!
//! The registry generates the rest: [`crate::api::Op`], [`crate::api::Request`],
//! [`crate::api::Response`], JSON decoding with field pointers, the dispatch, the HTTP route
//! `POST /v1/foo`, its OpenAPI entry, the batch/jobs `op: "foo"`, and the gRPC handler.

use std::fmt::Debug;

use serde::Serialize;
use serde::de::DeserializeOwned;

use super::Limits;
use crate::error::ApiError;

/// The facts of a request that go into its span and metrics.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RequestSummary {
    /// The c2d method, for the operations that discretise.
    pub method: Option<String>,
    /// The order of the main system, when known before building it.
    pub order: Option<usize>,
}

/// One operation of the contract.
pub trait Operation: 'static {
    /// The operation's name: batch `op`, URL segment `/v1/{name}`.
    const NAME: &'static str;
    /// One line for the OpenAPI document.
    const SUMMARY: &'static str;
    /// The JSON body.
    type Request: DeserializeOwned + Clone + Debug + PartialEq + Send + 'static;
    /// The answer.
    type Response: Serialize + Clone + Debug + PartialEq + Send + 'static;

    /// Validates the request and computes the answer (pure CPU work, no I/O).
    fn run(req: &Self::Request, limits: &Limits) -> Result<Self::Response, ApiError>;

    /// True when the request is certainly small: an a-priori bound of its work is a few tens
    /// of microseconds, so the service computes it inline (handing it to another thread
    /// costs several times more). False when in doubt.
    fn is_light(_req: &Self::Request) -> bool {
        false
    }

    /// What the request's span records.
    fn summary(_req: &Self::Request) -> RequestSummary {
        RequestSummary::default()
    }

    /// How many numbers the long arrays of the answer hold (sizes the JSON buffer).
    fn response_numbers(_resp: &Self::Response) -> usize {
        0
    }
}

/// Order bounds of a system as given, before building it: the tools of
/// [`Operation::is_light`] and [`Operation::summary`].
pub mod order {
    use crate::api::system::SystemSpec;

    /// Powers in an expression at most this are "small" for [`upper_bound`].
    const SMALL_POWER: u32 = 4;
    /// Expressions at most this long (bytes) may be judged small.
    const SHORT_EXPR: usize = 80;

    /// An upper bound of the order, or None when unknown (an expression with large powers
    /// or a long text).
    pub fn upper_bound(s: &SystemSpec) -> Option<usize> {
        if let Some(e) = &s.expr {
            let small_powers = e.split('^').skip(1).all(|rest| {
                let digits: String = rest
                    .trim_start_matches(['(', '-', '+', ' '])
                    .chars()
                    .take_while(|c| c.is_ascii_digit())
                    .collect();
                digits.parse::<u32>().is_ok_and(|p| p <= SMALL_POWER)
            });
            // every factor takes at least ~4 bytes of text
            return (e.len() <= SHORT_EXPR && small_powers).then_some(e.len() / 4 + 1);
        }
        let n = s
            .den
            .as_ref()
            .map(|d| d.len())
            .or(s.poles.as_ref().map(|p| p.len()))
            .or(s.a.as_ref().map(|a| a.len()))?;
        let m = s
            .num
            .as_ref()
            .map(|d| d.len())
            .or(s.zeros.as_ref().map(|z| z.len()))
            .unwrap_or(0);
        Some(n.max(m))
    }

    /// True when the order is known to be at most `max`.
    pub fn at_most(s: &SystemSpec, max: usize) -> bool {
        upper_bound(s).is_some_and(|n| n <= max)
    }

    /// A continuous system with a transport delay (whose margins need a search).
    pub fn continuous_delayed(s: &SystemSpec) -> bool {
        s.ts.is_none()
            && (s.delay.is_some_and(|d| d > 0.0)
                || s.expr.as_ref().is_some_and(|e| e.contains("exp")))
    }

    /// The order as the span reports it: the degree of the given denominator, the number of
    /// poles, or the size of A (None for an expression).
    pub fn reported(s: &SystemSpec) -> Option<usize> {
        s.den
            .as_ref()
            .map(|d| d.len().saturating_sub(1))
            .or(s.poles.as_ref().map(|p| p.len()))
            .or(s.a.as_ref().map(|a| a.len()))
    }
}
