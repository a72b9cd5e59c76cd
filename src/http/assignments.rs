//! `/v1/assignments/{grade,sheet,key}`: translate the body into `api::assignments`' requests
//! and compute them on the pool. A class of more than `max_sync_students` students, or any
//! class sent with `Prefer: respond-async` (RFC 7240), is graded as a job of the server's
//! job engine instead: one `grade_student` item per student, 202 + Location.

use axum::extract::{FromRequest, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::Response;
use serde::Serialize;
use sha2::{Digest, Sha256};

use super::extract::JsonBody;
use super::problem::ProblemResponse;
use super::{AppState, json_response};
use crate::api::assignments::{self, AssignmentGradeRequest, AssignmentStudentRequest};
use crate::api::decode_slice;
use crate::jobs::store::now_ms;
use crate::jobs::view::JobView;

/// The 202 answer of `POST /v1/assignments/grade` for a class graded as a job.
#[derive(Clone, Debug, Serialize, utoipa::ToSchema)]
pub struct AssignmentJobAccepted {
    /// The job, as `GET /v1/jobs/{id}` answers it (also in the Location header). Its
    /// results are one per student, in the order of the synchronous answer's `results`:
    /// `{"id": student id, "ok": true, "result": the student's graded assignment}`.
    pub job: JobView,
    /// The students the job grades.
    pub students: usize,
    /// What the teacher should know (a submission of a student not in the roster).
    pub warnings: Vec<String>,
}

/// True when the request's `Prefer` header asks for an asynchronous answer.
fn prefers_async(h: &HeaderMap) -> bool {
    h.get_all("prefer").iter().any(|v| {
        v.to_str().is_ok_and(|s| {
            s.split(',').any(|p| {
                p.split(';')
                    .next()
                    .is_some_and(|t| t.trim().eq_ignore_ascii_case("respond-async"))
            })
        })
    })
}

/// `POST /v1/assignments/grade`: a class's submissions graded (every answer through
/// `grade`, in parallel on the compute pool, under the batch time budget) — or, for a big
/// class or on `Prefer: respond-async`, accepted as a job (see the module doc). A server
/// without jobs grades every class at once (up to `max_students`).
pub async fn grade(
    State(app): State<AppState>,
    req: axum::extract::Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "assignment_grade");
    let caller = super::guard::caller_of(req.extensions());
    let owner = super::jobs::owner(req.extensions());
    let asked_async = prefers_async(req.headers());
    let key = super::jobs::idempotency_key(req.headers())?;
    let JsonBody(body) = JsonBody::from_request(req, &app).await?;
    let r: AssignmentGradeRequest = decode_slice(&body)?;
    let problems = r
        .assignment
        .get("problem")
        .and_then(serde_json::Value::as_array)
        .map_or(1, |p| p.len().max(1));
    let students = assignments::class_size(&r);
    app.access
        .admit_items(&caller, (students.max(1) * problems) as u64)?;
    let big = students > app.service.limits().max_sync_students;
    let Some(jobs) = app.jobs.as_ref().filter(|_| asked_async || big) else {
        let resp = app
            .service
            .compute_batch("assignment_grade", move |limits| {
                assignments::grade(&r, limits)
            })
            .await?;
        return Ok(json_response(&resp));
    };
    let class = app
        .service
        .compute_batch("assignment_job", move |limits| {
            assignments::class_job(&r, limits)
        })
        .await?;
    let digest: String = Sha256::digest(&body)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let students = class.items.len();
    let accepted = jobs
        .submit(
            &owner,
            key,
            format!("assignments/grade:{digest}"),
            class.items,
        )
        .await?;
    let view = JobView::of(&accepted.job, now_ms());
    let location = HeaderValue::from_str(&view.links.this).ok();
    let mut resp = json_response(&AssignmentJobAccepted {
        job: view,
        students,
        warnings: class.warnings,
    });
    // a replay of an idempotency key names the same job, with the same answer
    *resp.status_mut() = StatusCode::ACCEPTED;
    if let Some(v) = location {
        resp.headers_mut().insert(header::LOCATION, v);
    }
    if asked_async {
        resp.headers_mut().insert(
            "preference-applied",
            HeaderValue::from_static("respond-async"),
        );
    }
    Ok(resp)
}

/// Reads a sheet or key body.
async fn student_body(
    app: &AppState,
    req: axum::extract::Request,
) -> Result<AssignmentStudentRequest, ProblemResponse> {
    let JsonBody(body) = JsonBody::from_request(req, app).await?;
    Ok(decode_slice(&body)?)
}

/// `POST /v1/assignments/sheet`: a student's sheet.
pub async fn sheet(
    State(app): State<AppState>,
    req: axum::extract::Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "assignment_sheet");
    let r = student_body(&app, req).await?;
    let resp = app
        .service
        .compute_batch("assignment_sheet", move |limits| {
            assignments::sheet(&r, limits)
        })
        .await?;
    Ok(json_response(&resp))
}

/// `POST /v1/assignments/key`: a student's key (a submission that earns full marks).
pub async fn key(
    State(app): State<AppState>,
    req: axum::extract::Request,
) -> Result<Response, ProblemResponse> {
    tracing::Span::current().record("op", "assignment_key");
    let r = student_body(&app, req).await?;
    let resp = app
        .service
        .compute_batch("assignment_key", move |limits| assignments::key(&r, limits))
        .await?;
    Ok(json_response(&resp))
}
