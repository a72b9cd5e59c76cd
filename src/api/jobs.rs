//! Async jobs, transport-neutral: how a submission body becomes items, and the limits and
//! errors every door shares. (The job's view is [`crate::jobs::view`]: it reads the store's
//! records, and `api` depends on nothing of `jobs`.)

use serde_json::Value;

use crate::error::{ApiError, ErrorKind};

/// The items of a JSON submission `{"requests": [item, ...]}`, each re-encoded as one
/// NDJSON line; at most `max_items`.
pub fn items_from_json(body: &[u8], max_items: usize) -> Result<Vec<Vec<u8>>, ApiError> {
    let v: Value = super::decode_slice(body)?;
    let Value::Object(mut obj) = v else {
        return Err(ApiError::new(
            ErrorKind::InvalidArgument,
            "a job body is {\"requests\": [...]} (or NDJSON lines with Content-Type: application/x-ndjson)",
        )
        .with_field(""));
    };
    if let Some(k) = obj.keys().find(|k| k.as_str() != "requests") {
        return Err(ApiError::new(
            ErrorKind::InvalidArgument,
            format!("unknown member '{k}'; a job body has only 'requests'"),
        )
        .with_field(format!("/{k}")));
    }
    let Some(Value::Array(items)) = obj.remove("requests") else {
        return Err(ApiError::new(
            ErrorKind::InvalidArgument,
            "'requests' must be an array of batch items {\"id\", \"op\", \"params\"}",
        )
        .with_field("/requests"));
    };
    check_count(items.len(), max_items, "/requests")?;
    if items.is_empty() {
        return Err(empty("/requests"));
    }
    Ok(items
        .into_iter()
        .map(|item| serde_json::to_vec(&item).unwrap_or_default())
        .collect())
}

/// The error of a job without items (`at`: the pointer of the item list).
pub fn empty(at: &str) -> ApiError {
    ApiError::new(
        ErrorKind::InvalidArgument,
        "a job needs at least one item (a batch item {\"id\", \"op\", \"params\"}; in NDJSON one per line)",
    )
    .with_field(at)
}

/// `n` items against a job's limit of `max`: above it, a payload_too_large error (HTTP 413,
/// gRPC RESOURCE_EXHAUSTED) at pointer `at`, the same over every door.
pub fn check_count(n: usize, max: usize, at: &str) -> Result<(), ApiError> {
    if n > max {
        return Err(ApiError::new(
            ErrorKind::PayloadTooLarge,
            format!(
                "a job holds at most {max} items, this one has more (configurable: --max-job-items / PULSO_MAX_JOB_ITEMS); split it into several jobs"
            ),
        )
        .with_field(at));
    }
    Ok(())
}

/// The item lines of an NDJSON job upload (blank lines skipped; a malformed line is kept
/// and gets an error result when it runs); at most `max_items`.
pub fn items_from_ndjson(body: &[u8], max_items: usize) -> Result<Vec<Vec<u8>>, ApiError> {
    let mut items = Vec::new();
    for line in super::ndjson::split_all(body) {
        if let super::ndjson::Line::Item { bytes, .. } = line {
            items.push(bytes);
            check_count(items.len(), max_items, "")?;
        }
    }
    if items.is_empty() {
        return Err(empty(""));
    }
    Ok(items)
}

/// An idempotency key as sent: 1 to 255 visible ASCII characters.
pub fn check_idempotency_key(key: &str) -> Result<(), ApiError> {
    if key.is_empty() || key.len() > 255 || !key.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(ApiError::new(
            ErrorKind::InvalidArgument,
            "the idempotency key must be 1 to 255 visible ASCII characters",
        )
        .with_field("/headers/idempotency-key"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ndjson_items_skip_blank_lines_and_count() {
        let items = items_from_ndjson(b"{\"op\":\"c2d\"}\n\n  \nnot json\r\n", 10).unwrap();
        assert_eq!(
            items,
            vec![b"{\"op\":\"c2d\"}".to_vec(), b"not json".to_vec()]
        );
        let e = items_from_ndjson(b"a\nb\nc\n", 2).unwrap_err();
        assert_eq!(e.kind, ErrorKind::PayloadTooLarge);
        assert!(items_from_ndjson(b"\n\n", 2).is_err());
    }

    #[test]
    fn json_items_name_their_errors() {
        let e = items_from_json(b"{\"requests\": 3}", 10).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/requests"));
        let e = items_from_json(b"{\"request\": []}", 10).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("/request"));
        let items = items_from_json(b"{\"requests\": [{\"op\":\"step\"}, 5]}", 10).unwrap();
        assert_eq!(items.len(), 2);
    }
}
