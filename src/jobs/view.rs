//! A job as every door answers it (`GET /v1/jobs/{id}`, gRPC `Job`).

use serde::Serialize;

use super::store::{JobRecord, JobStatus};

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
}
