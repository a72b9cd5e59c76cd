//! The OpenAPI document, generated from the request/response types (utoipa). A committed
//! copy (`openapi.json`) is checked against it by a test, so drift breaks the build.

use utoipa::OpenApi;

use super::assignments::AssignmentJobAccepted;
use super::problem::Problem;
use crate::api::Op;
use crate::api::assignments::{
    AssignmentGradeRequest, AssignmentGradeResponse, AssignmentKeyResponse,
    AssignmentStudentRequest,
};
use crate::api::batch::{BatchRequest, BatchResponse};
use crate::api::system::SystemSpec;
use crate::assignment::render::Sheet;
use crate::jobs::view::JobView;
use crate::plot::{C2dOverlay, PlotOptions};

/// The 200 answer and the problem statuses of an operation route.
macro_rules! op_path {
    ($name:ident, $path:expr, $req:ty, $resp:ty) => {
        #[utoipa::path(
            post,
            path = $path,
            request_body(content = $req, content_type = "application/json"),
            responses(
                (status = 200, description = "The result", body = $resp),
                (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member", body = Problem, content_type = "application/problem+json"),
                (status = 413, description = "Body larger than the limit", body = Problem, content_type = "application/problem+json"),
                (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
                (status = 422, description = "Valid input whose result overflows or cannot be computed", body = Problem, content_type = "application/problem+json"),
                (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
                (status = 504, description = "The computation exceeded the compute timeout", body = Problem, content_type = "application/problem+json"),
            ),
            tag = "analysis"
        )]
        #[allow(dead_code)]
        fn $name() {}
    };
}

/// The paths of the operations of the registry, and the document.
macro_rules! api_doc {
    ($($variant:ident $module:ident $req:ident $resp:ident,)*) => {
        /// One stub per operation of the registry (utoipa reads its attribute).
        mod operations {
            use super::Problem;
            $(
                op_path!(
                    $module,
                    concat!("/v1/", stringify!($module)),
                    crate::api::$module::$req,
                    crate::api::$module::$resp
                );
            )*
        }

        /// The document.
        #[derive(OpenApi)]
        #[openapi(
            info(
                title = "pulso",
                description = "Analysis of sampled-data control systems: c2d with every classic method and exact delays, closed loops, exact margins, step responses. Definitions: docs/CONVENTIONS.md; every response carries the `conventions` it applied.",
                license(name = "MIT OR Apache-2.0")
            ),
            paths(
                $(operations::$module,)*
                batch,
                assignments_grade,
                assignments_sheet,
                assignments_key,
                plot,
                plot_response,
                echo,
                jobs_submit,
                jobs_get,
                jobs_cancel,
                jobs_delete,
                jobs_results,
                healthz,
                readyz,
                metrics,
                playground,
                static_file
            ),
            components(schemas(Problem, JobView, PlotOptions, C2dOverlay))
        )]
        pub struct ApiDoc;
    };
}

#[utoipa::path(
    post,
    path = "/v1/batch",
    summary = "Many requests of any operation; results in input order (NDJSON streaming with Content-Type: application/x-ndjson)",
    request_body(content = BatchRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The results, in input order", body = BatchResponse),
        (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 504, description = "The batch exceeded its time budget", body = Problem, content_type = "application/problem+json"),
    ),
    tag = "analysis"
)]
#[allow(dead_code)]
fn batch() {}

#[utoipa::path(
    post,
    path = "/v1/assignments/grade",
    summary = "A class's submissions to an assignment graded: points per asked field, every answer through grade (stateless: the assignment's JSON form travels in the body)",
    description = "The assignment is validated first (its errors point into /assignment: an unknown op, a params member the op does not take, an asked field that is not in the op's response, an undefined {variable}, a variant that does not compute). Each student's variables are drawn from (seed, student, problem) by the function of docs/ASSIGNMENTS.md, or given in `variables`. A field earns its points when grade's verdict is `correct`; a missing answer is `incorrect`, \"no answer\" (\"no submission\" for a roster student without one); answers for unknown problems or unasked fields are listed in `unmatched`. Rules across members that JSON Schema cannot state are answered 400 with the member's pointer.",
    params(
        ("Prefer" = Option<String>, Header, description = "`respond-async` (RFC 7240): grade the class as a job whatever its size (answered with Preference-Applied: respond-async; a server without jobs ignores it and answers at once)"),
        ("Idempotency-Key" = Option<String>, Header, description = "For a class graded as a job: the same key and body return the same job; another body is a 409")
    ),
    request_body(content = AssignmentGradeRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "One result per student", body = AssignmentGradeResponse),
        (status = 202, description = "A class of more than max_sync_students students (default 200), or sent with Prefer: respond-async, accepted as a job of one grade_student item per student (Location: /v1/jobs/{id}); its results, in the order of the synchronous `results`, are each student's graded assignment. The same Idempotency-Key and body answer the same job again (202)", body = AssignmentJobAccepted),
        (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member", body = Problem, content_type = "application/problem+json"),
        (status = 409, description = "The idempotency key names a job with another body", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the limit, or more students than max_students", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "The job queue is full, or the caller's rate limit (Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A variant's result overflows or exceeds the work budget", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 504, description = "The grading exceeded the batch time budget", body = Problem, content_type = "application/problem+json"),
    ),
    tag = "assignments"
)]
#[allow(dead_code)]
fn assignments_grade() {}

#[utoipa::path(
    post,
    path = "/v1/assignments/sheet",
    summary = "A student's problem sheet: the statements with the student's numbers, the asked fields and their points",
    request_body(content = AssignmentStudentRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The sheet", body = Sheet),
        (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A variant's result overflows or exceeds the work budget", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 504, description = "The validation exceeded the batch time budget", body = Problem, content_type = "application/problem+json"),
    ),
    tag = "assignments"
)]
#[allow(dead_code)]
fn assignments_sheet() {}

#[utoipa::path(
    post,
    path = "/v1/assignments/key",
    summary = "A student's answer key, in the shape of a submission (graded, it earns full marks)",
    request_body(content = AssignmentStudentRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "The key", body = AssignmentKeyResponse),
        (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "A variant's result overflows or exceeds the work budget", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 504, description = "The computation exceeded the batch time budget", body = Problem, content_type = "application/problem+json"),
    ),
    tag = "assignments"
)]
#[allow(dead_code)]
fn assignments_key() {}

/// The body of `POST /v1/plot/{kind}`: the analysis request the kind draws (`step`: a
/// step request; `bode`, `nyquist`: a frequency request; `pzmap`: an analyze request),
/// every member of it accepted and validated as by that operation, plus `plot`.
#[derive(utoipa::ToSchema)]
#[allow(dead_code)]
struct PlotBody {
    /// The system, as in the analysis request.
    system: SystemSpec,
    /// How to draw (every member optional).
    plot: Option<PlotOptions>,
}

#[utoipa::path(
    post,
    path = "/v1/plot/{kind}",
    summary = "An SVG picture (800x500 by default) of a step response, Bode or Nyquist diagram, or pole-zero map, drawn from the analysis operations' results (the response plot has its own path, /v1/plot/response)",
    description = "The body is the request of the analysis operation the kind draws (step: /v1/step; bode, nyquist: /v1/frequency; pzmap: /v1/analyze), validated exactly as there (the same problem details and field pointers), plus an optional `plot` object (size, title, a `c2d` overlay of the discretised system, further `overlay` systems, labels, axis ranges). Elements carry classes (`trace-0`, `settling-band`, `unit-circle`, `pole`, ...) and the root a `<title>` and `<desc>`.",
    params(("kind" = String, Path, description = "`step`, `bode`, `nyquist` or `pzmap` (`response`: see /v1/plot/response)")),
    request_body(content = PlotBody, content_type = "application/json"),
    responses(
        (status = 200, description = "The picture", body = String, content_type = "image/svg+xml"),
        (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member (the analysis operation's, or /plot/...)", body = Problem, content_type = "application/problem+json"),
        (status = 404, description = "Unknown plot kind", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Valid input whose result cannot be computed", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 504, description = "The rendering exceeded the compute timeout", body = Problem, content_type = "application/problem+json"),
    ),
    tag = "plots"
)]
#[allow(dead_code)]
fn plot() {}

/// The body of `POST /v1/plot/response`: a `simulate` request plus `plot` (its schema is
/// the simulate request's, with `plot`; src/http/contract.rs writes it).
#[derive(utoipa::ToSchema)]
#[allow(dead_code)]
struct ResponsePlotBody {
    /// The system, as in the simulate request.
    system: SystemSpec,
    /// How to draw (every member optional; no `c2d` or `overlay`).
    plot: Option<PlotOptions>,
}

#[utoipa::path(
    post,
    path = "/v1/plot/response",
    summary = "An SVG picture (800x500 by default) of the response y(t) to a chosen input from initial conditions, with the input u(t) beside it, drawn from the simulate operation's result",
    description = "The body is a simulate request (/v1/simulate), validated exactly as there (the same problem details and field pointers), plus an optional `plot` object (size, title, labels: the output's then the input's, axis ranges; no `c2d` or `overlay`: one system). Discrete responses are drawn as stairs with their samples, continuous ones as lines; the final value (when the limit exists) as a dashed line; a continuous impulse's Dirac parts as arrows. Elements carry classes (`trace-0` the output, `trace-1 input` the input, `samples`, `final-value`, `dirac`, ...) and the root a `<title>` and `<desc>`.",
    request_body(content = ResponsePlotBody, content_type = "application/json"),
    responses(
        (status = 200, description = "The picture", body = String, content_type = "image/svg+xml"),
        (status = 400, description = "Invalid input; `field` is the JSON pointer of the offending member (the simulate operation's, or /plot/...)", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "Body larger than the limit", body = Problem, content_type = "application/problem+json"),
        (status = 415, description = "Body is not JSON", body = Problem, content_type = "application/problem+json"),
        (status = 422, description = "Valid input whose result cannot be computed", body = Problem, content_type = "application/problem+json"),
        (status = 503, description = "At the concurrency limit or draining (see Retry-After)", body = Problem, content_type = "application/problem+json"),
        (status = 504, description = "The rendering exceeded the compute timeout", body = Problem, content_type = "application/problem+json"),
    ),
    tag = "plots"
)]
#[allow(dead_code)]
fn plot_response() {}

#[utoipa::path(get, path = "/", summary = "The playground: a page that calls this API from the browser (query: expr, ts, method, run, only)", responses((status = 200, description = "HTML", content_type = "text/html")), tag = "playground")]
#[allow(dead_code)]
fn playground() {}

#[utoipa::path(get, path = "/static/{file}", summary = "The playground's script and style sheet (embedded in the binary)", params(("file" = String, Path, description = "`playground.js` or `playground.css`")), responses((status = 200, description = "The file"), (status = 404, description = "No such file", body = Problem, content_type = "application/problem+json")), tag = "playground")]
#[allow(dead_code)]
fn static_file() {}

#[utoipa::path(
    post,
    path = "/v1/echo",
    summary = "The JSON body, answered unchanged: the HTTP + JSON stack with no computation (the benchmarks' no-op)",
    request_body(content = serde_json::Value, content_type = "application/json"),
    responses((status = 200, description = "The body it received"), (status = 400, description = "Not JSON", body = Problem, content_type = "application/problem+json")),
    tag = "service"
)]
#[allow(dead_code)]
fn echo() {}

#[utoipa::path(
    post,
    path = "/v1/jobs",
    summary = "Store a job of batch items (JSON {\"requests\": [...]} or NDJSON lines); it runs in the background on any replica",
    params(("Idempotency-Key" = Option<String>, Header, description = "The same key and body return the same job; another body is a 409")),
    request_body(content = BatchRequest, content_type = "application/json"),
    responses(
        (status = 202, description = "Accepted (Location: /v1/jobs/{id})", body = JobView),
        (status = 200, description = "The job an idempotency key already names", body = JobView),
        (status = 409, description = "The idempotency key names a job with another body", body = Problem, content_type = "application/problem+json"),
        (status = 413, description = "More items or bytes than a job holds", body = Problem, content_type = "application/problem+json"),
        (status = 429, description = "The queue is full (Retry-After)", body = Problem, content_type = "application/problem+json")
    ),
    tag = "jobs"
)]
#[allow(dead_code)]
fn jobs_submit() {}

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}",
    summary = "A job's status, counters, timestamps and ETA",
    params(("id" = String, Path, description = "The job id")),
    responses((status = 200, description = "The job", body = JobView), (status = 404, description = "Unknown, deleted, expired or not yours", body = Problem, content_type = "application/problem+json")),
    tag = "jobs"
)]
#[allow(dead_code)]
fn jobs_get() {}

#[utoipa::path(
    post,
    path = "/v1/jobs/{id}/cancel",
    summary = "Cancel a job: items not started are not run; the results computed are kept until the job expires (a finished job is left as it is)",
    params(("id" = String, Path, description = "The job id")),
    responses((status = 200, description = "The job after the request", body = JobView), (status = 404, description = "Unknown, deleted, expired or not yours", body = Problem, content_type = "application/problem+json")),
    tag = "jobs"
)]
#[allow(dead_code)]
fn jobs_cancel() {}

#[utoipa::path(
    delete,
    path = "/v1/jobs/{id}",
    summary = "Delete a job: cancelled if it runs, then removed with its input and results; afterwards every request about it is a 404",
    params(("id" = String, Path, description = "The job id")),
    responses((status = 204, description = "Deleted"), (status = 404, description = "Unknown, already deleted, expired or not yours", body = Problem, content_type = "application/problem+json")),
    tag = "jobs"
)]
#[allow(dead_code)]
fn jobs_delete() {}

#[utoipa::path(
    get,
    path = "/v1/jobs/{id}/results",
    summary = "Results in input order: a JSON page {id, status, total, completed, offset, limit, next_offset, results}, or with Accept: application/x-ndjson every result from offset on as it becomes available, until the job is over",
    params(
        ("id" = String, Path, description = "The job id"),
        ("offset" = Option<u64>, Query, description = "First item index (default 0)"),
        ("limit" = Option<u64>, Query, description = "Items per page (default 1000, at most 10000; a page also stops at 16 MiB)")
    ),
    responses((status = 200, description = "A page of results (while the job runs: the consecutive run from offset)"), (status = 400, description = "`offset` or `limit` is not a whole number in its range (`field`: /query/offset, /query/limit)", body = Problem, content_type = "application/problem+json"), (status = 404, description = "Unknown, expired or not yours", body = Problem, content_type = "application/problem+json")),
    tag = "jobs"
)]
#[allow(dead_code)]
fn jobs_results() {}

#[utoipa::path(get, path = "/healthz", responses((status = 200, description = "Alive")), tag = "service")]
#[allow(dead_code)]
fn healthz() {}

#[utoipa::path(get, path = "/readyz", responses((status = 200, description = "Ready"), (status = 503, description = "Draining", body = Problem, content_type = "application/problem+json")), tag = "service")]
#[allow(dead_code)]
fn readyz() {}

#[utoipa::path(get, path = "/metrics", responses((status = 200, description = "Prometheus text exposition", content_type = "text/plain")), tag = "service")]
#[allow(dead_code)]
fn metrics() {}

crate::api::for_each_operation!(api_doc);

/// The OpenAPI document as pretty JSON (with the crate version).
pub fn document_json() -> String {
    let mut doc = ApiDoc::openapi();
    doc.info.version = env!("CARGO_PKG_VERSION").to_string();
    for &op in Op::ALL {
        if let Some(post) = doc
            .paths
            .paths
            .get_mut(&op.route())
            .and_then(|item| item.post.as_mut())
        {
            post.summary = Some(op.summary().to_string());
        }
    }
    let mut value = match serde_json::to_value(&doc) {
        Ok(v) => v,
        Err(_) => return "{}".to_string(),
    };
    super::contract::refine(
        &mut value,
        &crate::api::Limits::default(),
        crate::jobs::JobsConfig::default().max_items,
    );
    serde_json::to_string_pretty(&value).unwrap_or_else(|_| "{}".to_string())
}
