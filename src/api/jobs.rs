//! Async jobs, transport-neutral: how a submission body becomes items, and the job and
//! results views every door answers.

use serde::Serialize;
use serde_json::Value;

use super::batch::is_blank;
use crate::error::{ApiError, ErrorKind};
use crate::jobs::store::{JobRecord, JobStatus};

/// Links of a job.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct JobLinks {
    /// This job.
    #[serde(rename = "self")]
    pub this: String,
    /// Its results (JSON pages; NDJSON with `Accept: application/x-ndjson`).
    pub results: String,
}

/// A job's state, as `GET /v1/jobs/{id}` answers it.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct JobView {
    /// The job id.
    pub id: String,
    /// `queued`, `running`, `succeeded`, `failed` or `cancelled`.
    pub status: JobStatus,
    /// Items submitted.
    pub total: u64,
    /// Items with a result (succeeded or failed).
    pub completed: u64,
    /// Items whose result is an error.
    pub failed_items: u64,
    /// Acceptance time (RFC 3339, UTC).
    pub created_at: String,
    /// First item started.
    pub started_at: Option<String>,
    /// End (succeeded or cancelled).
    pub finished_at: Option<String>,
    /// When the job and its results are deleted.
    pub expires_at: Option<String>,
    /// Estimated seconds to completion from the rate so far (running jobs).
    pub eta_seconds: Option<f64>,
    /// Where to find it.
    pub links: JobLinks,
}

impl JobView {
    /// The view of a stored job at `now_ms`.
    pub fn of(rec: &JobRecord, now_ms: i64) -> JobView {
        let eta_seconds = match (rec.status, rec.started_ms) {
            (JobStatus::Running, Some(start)) if rec.completed > 0 => {
                let elapsed = (now_ms - start).max(1) as f64 / 1000.0;
                let rate = rec.completed as f64 / elapsed;
                Some(
                    ((rec.total - rec.completed.min(rec.total)) as f64 / rate * 10.0).round()
                        / 10.0,
                )
            }
            (s, _) if s.is_terminal() => Some(0.0),
            _ => None,
        };
        JobView {
            id: rec.id.clone(),
            status: rec.status,
            total: rec.total,
            completed: rec.completed,
            failed_items: rec.failed_items,
            created_at: rfc3339(rec.created_ms),
            started_at: rec.started_ms.map(rfc3339),
            finished_at: rec.finished_ms.map(rfc3339),
            expires_at: rec.expires_ms.map(rfc3339),
            eta_seconds,
            links: JobLinks {
                this: format!("/v1/jobs/{}", rec.id),
                results: format!("/v1/jobs/{}/results", rec.id),
            },
        }
    }
}

/// Unix milliseconds as RFC 3339 UTC with milliseconds (`2026-12-15T07:42:18.123Z`);
/// the civil date from days since the epoch by H. Hinnant's `civil_from_days`.
pub fn rfc3339(ms: i64) -> String {
    let secs = ms.div_euclid(1000);
    let milli = ms.rem_euclid(1000);
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{milli:03}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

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

/// Cuts NDJSON into item lines (blank lines skipped; a malformed line is kept and gets an
/// error result when it runs).
pub fn items_from_ndjson(body: &[u8], max_items: usize) -> Result<Vec<Vec<u8>>, ApiError> {
    let mut out = Vec::new();
    for line in body.split(|&b| b == b'\n') {
        if is_blank(line) {
            continue;
        }
        out.push(line.strip_suffix(b"\r").unwrap_or(line).to_vec());
        check_count(out.len(), max_items, "")?;
    }
    if out.is_empty() {
        return Err(empty(""));
    }
    Ok(out)
}

fn empty(at: &str) -> ApiError {
    ApiError::new(ErrorKind::InvalidArgument, "a job needs at least one item").with_field(at)
}

fn check_count(n: usize, max: usize, at: &str) -> Result<(), ApiError> {
    if n > max {
        return Err(ApiError::new(
            ErrorKind::PayloadTooLarge,
            format!(
                "a job holds at most {max} items (configurable: --max-job-items / PULSO_MAX_JOB_ITEMS)"
            ),
        )
        .with_field(at));
    }
    Ok(())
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
    fn rfc3339_matches_known_instants() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00.000Z");
        // 2026-12-15T07:42:18.123Z (date -d @1797320538)
        assert_eq!(rfc3339(1_797_320_538_123), "2026-12-15T07:42:18.123Z");
        // a leap day
        assert_eq!(rfc3339(951_782_400_000), "2000-02-29T00:00:00.000Z");
    }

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
