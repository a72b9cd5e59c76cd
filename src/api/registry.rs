//! The registry of operations: one table, [`for_each_operation!`], from which every list of
//! operations is generated — [`Op`], [`Request`], [`Response`], their JSON decoding, the
//! dispatch, and (in their own modules, through the same table) the HTTP routes, the
//! OpenAPI paths and the gRPC handlers. See [`super::operation`] for how to add one.

use super::operation::{Operation, RequestSummary};
use super::{Limits, decode_fast, decode_from, decode_value, json_error};
use crate::error::ApiError;

/// The table of operations, in documentation order: `Variant module Request Response`.
/// `Variant` is the marker type `api::module::Variant` implementing [`Operation`] and the
/// gRPC method name; `module` is the operation's name (`/v1/module`, batch `op`) and the
/// gRPC handler; `Request`/`Response` are the type names in `api::module` and in the proto.
///
/// Call it with the name of a macro that takes the rows: `for_each_operation!(my_macro)`.
macro_rules! for_each_operation {
    ($then:ident) => {
        $then! {
            C2d c2d C2dRequest C2dResponse,
            Feedback feedback FeedbackRequest FeedbackResponse,
            Margins margins MarginsRequest MarginsResponse,
            Step step StepRequest StepResponse,
            Simulate simulate SimulateRequest SimulateResponse,
            Analyze analyze AnalyzeRequest AnalyzeResponse,
            Frequency frequency FrequencyRequest FrequencyResponse,
            SteadyState steady_state SteadyStateRequest SteadyStateResponse,
            Compare compare CompareRequest CompareResponse,
            Grade grade GradeRequest GradeResponse,
            GradeStudent grade_student GradeStudentRequest GradeStudentResponse,
        }
    };
}
pub(crate) use for_each_operation;

/// An operation of the table, with its place in the untyped enums.
pub trait Registered: Operation {
    /// Its tag.
    const OP: Op;
    /// Its request in the untyped enum.
    fn wrap(req: Self::Request) -> Request;
}

macro_rules! define_operations {
    ($($variant:ident $module:ident $req:ident $resp:ident,)*) => {
        /// The operations.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum Op {
            $(
                #[doc = concat!("`", stringify!($module), "`")]
                $variant,
            )*
        }

        impl Op {
            /// Every operation, in documentation order.
            pub const ALL: &'static [Op] = &[$(Op::$variant),*];

            /// The operation's name (batch `op`, URL segment).
            pub fn name(self) -> &'static str {
                match self {
                    $(Op::$variant => <super::$module::$variant as Operation>::NAME,)*
                }
            }

            /// One line describing it.
            pub fn summary(self) -> &'static str {
                match self {
                    $(Op::$variant => <super::$module::$variant as Operation>::SUMMARY,)*
                }
            }
        }

        /// A request of any operation. Each is boxed: the enum is a pointer and a tag, so
        /// returning it through the decoders' `Result`s and the batch slots moves 16
        /// bytes, not the largest request (feedback's three systems, about 1 KiB: its
        /// moves were 5 % of a c2d batch item).
        #[derive(Clone, Debug, PartialEq)]
        pub enum Request {
            $(
                #[doc = concat!("`", stringify!($module), "`")]
                $variant(Box<super::$module::$req>),
            )*
        }

        /// A response of any operation (serialises as the operation's own object).
        #[derive(Clone, Debug, serde::Serialize, PartialEq, utoipa::ToSchema)]
        #[serde(untagged)]
        pub enum Response {
            $(
                #[doc = concat!("`", stringify!($module), "`")]
                $variant(super::$module::$resp),
            )*
        }

        $(
            impl Registered for super::$module::$variant {
                const OP: Op = Op::$variant;
                fn wrap(req: Self::Request) -> Request {
                    Request::$variant(Box::new(req))
                }
            }
        )*

        impl Request {
            /// The operation.
            pub fn op(&self) -> Op {
                match self {
                    $(Request::$variant(_) => Op::$variant,)*
                }
            }

            /// Decodes an operation's body from JSON bytes (errors carry JSON pointers).
            /// Valid bodies take the plain serde path; only a failing one is decoded again
            /// with path tracking to name the offending field.
            pub fn from_slice(op: Op, body: &[u8]) -> Result<Request, ApiError> {
                if let Some(r) = Request::from_slice_fast(op, body) {
                    return Ok(r);
                }
                let mut de = serde_json::Deserializer::from_slice(body);
                let r = match op {
                    $(Op::$variant => Request::$variant(Box::new(decode_from(&mut de)?)),)*
                };
                de.end().map_err(json_error)?;
                Ok(r)
            }

            /// Decodes a valid operation body from JSON bytes without path tracking;
            /// `None` when it is not valid (then [`Request::from_slice`] or
            /// [`Request::from_value`] gives the error).
            pub fn from_slice_fast(op: Op, body: &[u8]) -> Option<Request> {
                match op {
                    $(Op::$variant => decode_fast(body).map(|r| Request::$variant(Box::new(r))),)*
                }
            }

            /// Decodes a valid body of `op` from any deserializer, as
            /// [`Request::from_slice_fast`] does from bytes (structs from objects only, no
            /// path tracking): the batch lines read their `params` through it in place.
            pub(crate) fn deserialize_op<'de, D: serde::Deserializer<'de>>(
                op: Op,
                d: D,
            ) -> Result<Request, D::Error> {
                Ok(match op {
                    $(Op::$variant => Request::$variant(Box::new(
                        <super::$module::$req as serde::Deserialize>::deserialize(
                            super::maps_only::MapsOnly(d),
                        )?,
                    )),)*
                })
            }

            /// Decodes an operation's body from a JSON value.
            pub fn from_value(op: Op, v: serde_json::Value) -> Result<Request, ApiError> {
                Ok(match op {
                    $(Op::$variant => Request::$variant(Box::new(decode_value(v)?)),)*
                })
            }

            /// See [`Operation::is_light`].
            pub fn is_light(&self) -> bool {
                match self {
                    $(Request::$variant(r) => super::$module::$variant::is_light(r),)*
                }
            }

            /// See [`Operation::summary`].
            pub fn summary(&self) -> RequestSummary {
                match self {
                    $(Request::$variant(r) => super::$module::$variant::summary(r),)*
                }
            }

            /// Validates and computes (no budget scope: see [`super::execute`]).
            pub(super) fn dispatch(&self, limits: &Limits) -> Result<Response, ApiError> {
                match self {
                    $(Request::$variant(r) => {
                        super::$module::$variant::run(r, limits).map(Response::$variant)
                    })*
                }
            }
        }

        impl Response {
            /// About how many bytes its JSON takes (24 per number of the long arrays, plus
            /// 1 KiB).
            pub fn json_size_hint(&self) -> usize {
                let numbers = match self {
                    $(Response::$variant(r) => super::$module::$variant::response_numbers(r),)*
                };
                super::json_size_hint(numbers)
            }
        }
    };
}

for_each_operation!(define_operations);

impl Op {
    /// Looks an operation up by name.
    pub fn from_name(name: &str) -> Option<Op> {
        Op::ALL.iter().copied().find(|o| o.name() == name)
    }

    /// The HTTP route of the operation, `/v1/{name}`.
    pub fn route(self) -> String {
        format!("/v1/{}", self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_round_trip() {
        let mut names: Vec<&str> = Op::ALL.iter().map(|o| o.name()).collect();
        for op in Op::ALL {
            assert_eq!(Op::from_name(op.name()), Some(*op));
            assert!(!op.summary().is_empty(), "{} has no summary", op.name());
        }
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), Op::ALL.len());
        assert_eq!(Op::from_name("nope"), None);
    }

    #[test]
    fn a_wrapped_request_reports_its_operation() {
        let body = serde_json::json!({"system": {"num": [1.0], "den": [1.0, 1.0]}, "ts": 0.1});
        let req: super::super::c2d::C2dRequest = decode_value(body).unwrap();
        let wrapped = <super::super::c2d::C2d as Registered>::wrap(req);
        assert_eq!(wrapped.op(), Op::C2d);
        assert_eq!(<super::super::c2d::C2d as Registered>::OP, Op::C2d);
    }
}
