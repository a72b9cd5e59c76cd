//! [`ApiError`] to [`tonic::Status`], once for the gRPC door: the code from an exhaustive
//! match over [`ErrorKind`] (no wildcard arm: a new kind breaks this build until it is
//! mapped), the message of the error, and rich details (`google.rpc.Status` in
//! `grpc-status-details-bin`): an `ErrorInfo` whose reason is the machine code
//! (`INVALID_ARGUMENT`, `PAYLOAD_TOO_LARGE`, ...) in domain `pulso`, a `BadRequest` field
//! violation carrying the JSON pointer of the offending input when there is one, and a
//! `RetryInfo` when a retry makes sense after `retry_after` seconds. The status message
//! starts with the pointer too (`/system/den: den is empty; ...`), so a client that reads
//! only the message still sees which input is wrong ([`status_message`]).

use std::collections::HashMap;
use std::time::Duration;

use tonic::{Code, Status};
use tonic_types::{ErrorDetails, StatusExt};

use crate::error::{ApiError, ErrorKind};

/// The `ErrorInfo.domain` of pulso's errors.
pub const ERROR_DOMAIN: &str = "pulso";

/// The gRPC code of an error kind.
#[deny(clippy::wildcard_enum_match_arm)]
pub fn code_of(kind: ErrorKind) -> Code {
    match kind {
        ErrorKind::InvalidArgument => Code::InvalidArgument,
        ErrorKind::OutOfRange => Code::OutOfRange,
        ErrorKind::NotFound => Code::NotFound,
        ErrorKind::AlreadyExists => Code::AlreadyExists,
        ErrorKind::ResourceExhausted => Code::ResourceExhausted,
        ErrorKind::PayloadTooLarge => Code::ResourceExhausted,
        ErrorKind::UnsupportedMediaType => Code::InvalidArgument,
        ErrorKind::Unauthenticated => Code::Unauthenticated,
        ErrorKind::Unavailable => Code::Unavailable,
        ErrorKind::DeadlineExceeded => Code::DeadlineExceeded,
        ErrorKind::RequestTimeout => Code::DeadlineExceeded,
        ErrorKind::Unimplemented => Code::Unimplemented,
        // gRPC has no methods per route: a method that is not there is unimplemented
        ErrorKind::MethodNotAllowed => Code::Unimplemented,
        ErrorKind::Internal => Code::Internal,
    }
}

/// The canonical name of a gRPC code (`OK`, `INVALID_ARGUMENT`, ...), the `code` label
/// of `grpc_requests_total`.
#[deny(clippy::wildcard_enum_match_arm)]
pub fn code_name(code: Code) -> &'static str {
    match code {
        Code::Ok => "OK",
        Code::Cancelled => "CANCELLED",
        Code::Unknown => "UNKNOWN",
        Code::InvalidArgument => "INVALID_ARGUMENT",
        Code::DeadlineExceeded => "DEADLINE_EXCEEDED",
        Code::NotFound => "NOT_FOUND",
        Code::AlreadyExists => "ALREADY_EXISTS",
        Code::PermissionDenied => "PERMISSION_DENIED",
        Code::ResourceExhausted => "RESOURCE_EXHAUSTED",
        Code::FailedPrecondition => "FAILED_PRECONDITION",
        Code::Aborted => "ABORTED",
        Code::OutOfRange => "OUT_OF_RANGE",
        Code::Unimplemented => "UNIMPLEMENTED",
        Code::Internal => "INTERNAL",
        Code::Unavailable => "UNAVAILABLE",
        Code::DataLoss => "DATA_LOSS",
        Code::Unauthenticated => "UNAUTHENTICATED",
    }
}

/// The status message of an error: `"{pointer}: {message}"` when the error names a
/// non-empty pointer, else the message (the HTTP `detail` is the message alone, with the
/// pointer in `field`).
pub fn status_message(e: &ApiError) -> String {
    match e.field.as_deref() {
        Some(f) if !f.is_empty() => format!("{f}: {}", e.message),
        _ => e.message.clone(),
    }
}

/// The status of an error: its code, its message and the rich details described above.
pub fn to_status(e: &ApiError) -> Status {
    let mut details = ErrorDetails::new();
    let mut metadata = HashMap::new();
    if let Some(field) = &e.field {
        metadata.insert("field".to_string(), field.clone());
    }
    details.set_error_info(e.kind.code().to_ascii_uppercase(), ERROR_DOMAIN, metadata);
    if let Some(field) = &e.field {
        details.add_bad_request_violation(field.clone(), e.message.clone());
    }
    if let Some(secs) = e.retry_after {
        details.set_retry_info(Some(Duration::from_secs(secs)));
    }
    Status::with_error_details(code_of(e.kind), status_message(e), details)
}

impl From<ApiError> for Status {
    fn from(e: ApiError) -> Self {
        to_status(&e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_becomes_a_bad_request_violation() {
        let s = to_status(&ApiError::invalid("/system/ts", "ts must be > 0"));
        assert_eq!(s.code(), Code::InvalidArgument);
        assert_eq!(s.message(), "/system/ts: ts must be > 0");
        let d = s.get_error_details();
        let br = d.bad_request().expect("bad request");
        assert_eq!(br.field_violations.len(), 1);
        assert_eq!(br.field_violations[0].field, "/system/ts");
        assert_eq!(br.field_violations[0].description, "ts must be > 0");
        let info = d.error_info().expect("error info");
        assert_eq!(info.reason, "INVALID_ARGUMENT");
        assert_eq!(info.domain, ERROR_DOMAIN);
        assert!(d.retry_info().is_none());
    }

    #[test]
    fn retry_after_becomes_retry_info() {
        let s = to_status(&ApiError::new(ErrorKind::Unavailable, "busy").retry_after(3));
        assert_eq!(s.code(), Code::Unavailable);
        let d = s.get_error_details();
        assert!(d.bad_request().is_none());
        assert_eq!(s.message(), "busy", "no pointer, no prefix");
        let r = d.retry_info().expect("retry info");
        assert_eq!(r.retry_delay, Some(Duration::from_secs(3)));
    }

    #[test]
    fn every_kind_has_its_code() {
        use ErrorKind::*;
        let cases = [
            (InvalidArgument, Code::InvalidArgument),
            (OutOfRange, Code::OutOfRange),
            (NotFound, Code::NotFound),
            (AlreadyExists, Code::AlreadyExists),
            (ResourceExhausted, Code::ResourceExhausted),
            (PayloadTooLarge, Code::ResourceExhausted),
            (UnsupportedMediaType, Code::InvalidArgument),
            (Unauthenticated, Code::Unauthenticated),
            (Unavailable, Code::Unavailable),
            (DeadlineExceeded, Code::DeadlineExceeded),
            (Unimplemented, Code::Unimplemented),
            (MethodNotAllowed, Code::Unimplemented),
            (Internal, Code::Internal),
        ];
        for (kind, code) in cases {
            assert_eq!(code_of(kind), code, "{kind:?}");
            assert_eq!(to_status(&ApiError::new(kind, "m")).code(), code);
        }
    }
}
