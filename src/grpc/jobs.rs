//! `pulso.v1.JobsService`: the gRPC door of the async jobs, over the same [`Jobs`] as
//! `/v1/jobs`. `Results` is a server stream fed by a spawned producer through a bounded
//! channel (it polls the store while a followed job runs).

use futures_util::StreamExt;
use serde_json::Value;
use tonic::Status;

use super::call::unary;
use super::convert::{batch_item_to_json, json_to_struct, json_to_value};
use super::pb;
use super::pb::jobs_service_server::JobsService;
use super::status::to_status;
use crate::access::Caller;
use crate::api::jobs::{check_count, check_idempotency_key, empty};
use crate::error::{ApiError, ErrorKind};
use crate::jobs::Jobs;
use crate::jobs::store::now_ms;
use crate::jobs::view::JobView;

/// Full method paths (the `method` label of metrics and spans).
pub mod methods {
    /// `Submit`.
    pub const SUBMIT: &str = "/pulso.v1.JobsService/Submit";
    /// `Get`.
    pub const GET: &str = "/pulso.v1.JobsService/Get";
    /// `Results`.
    pub const RESULTS: &str = "/pulso.v1.JobsService/Results";
    /// `Cancel`.
    pub const CANCEL: &str = "/pulso.v1.JobsService/Cancel";
    /// `Delete`.
    pub const DELETE: &str = "/pulso.v1.JobsService/Delete";
}

/// Rows read from the store at a time.
const PAGE: u64 = 1_000;

/// The JobsService implementation.
#[derive(Clone)]
pub struct JobsDoor {
    jobs: Jobs,
    access: std::sync::Arc<crate::access::Access>,
}

impl JobsDoor {
    /// Over the process's jobs, with its access policy (item rate limits).
    pub fn new(jobs: Jobs, access: std::sync::Arc<crate::access::Access>) -> Self {
        JobsDoor { jobs, access }
    }

    async fn frame<P, R, Fut>(
        &self,
        method: &'static str,
        request: tonic::Request<P>,
        work: impl FnOnce(Jobs, Caller, P) -> Fut,
    ) -> Result<tonic::Response<R>, Status>
    where
        Fut: Future<Output = Result<R, ApiError>>,
    {
        let jobs = self.jobs.clone();
        unary(method, "jobs", request, |caller, msg| {
            work(jobs, caller, msg)
        })
        .await
    }
}

fn job_pb(v: JobView, created: bool) -> pb::Job {
    pb::Job {
        id: v.id,
        status: v.status.as_str().to_string(),
        total: v.total,
        completed: v.completed,
        failed_items: v.failed_items,
        created_at: v.created_at,
        started_at: v.started_at,
        finished_at: v.finished_at,
        expires_at: v.expires_at,
        eta_seconds: v.eta_seconds,
        created,
    }
}

/// A stored result line (`{"id", "ok", "result" | "error"}`) as its message.
pub fn stored_result_to_pb(line: &str) -> pb::BatchResult {
    let v: Value = serde_json::from_str(line).unwrap_or(Value::Null);
    let error = v.get("error").map(|e| pb::ErrorBody {
        code: e["code"].as_str().unwrap_or("internal").to_string(),
        message: e["message"].as_str().unwrap_or("").to_string(),
        field: e["field"].as_str().map(str::to_string),
        line: e["line"].as_u64(),
    });
    pb::BatchResult {
        id: Some(json_to_value(v.get("id").cloned().unwrap_or(Value::Null))),
        ok: v["ok"].as_bool().unwrap_or(false),
        result: v
            .get("result")
            .cloned()
            .and_then(|r| json_to_struct(r).ok()),
        error,
    }
}

fn require_id(id: &str) -> Result<(), ApiError> {
    if id.is_empty() {
        return Err(ApiError::new(ErrorKind::InvalidArgument, "give the job id").with_field("/id"));
    }
    Ok(())
}

#[tonic::async_trait]
impl JobsService for JobsDoor {
    async fn submit(
        &self,
        request: tonic::Request<pb::SubmitJobRequest>,
    ) -> Result<tonic::Response<pb::Job>, Status> {
        let access = self.access.clone();
        self.frame(methods::SUBMIT, request, |jobs, caller, msg| async move {
            if let Some(k) = &msg.idempotency_key {
                check_idempotency_key(k).map_err(|e| e.with_field("/idempotency_key"))?;
            }
            check_count(msg.requests.len(), jobs.config().max_items, "/requests")?;
            let mut lines = Vec::with_capacity(msg.requests.len());
            for (i, item) in msg.requests.into_iter().enumerate() {
                let v = batch_item_to_json(item)
                    .map_err(|(_, e)| e.under(&format!("/requests/{i}")))?;
                lines.push(serde_json::to_vec(&v).unwrap_or_default());
            }
            if lines.is_empty() {
                return Err(empty("/requests"));
            }
            access.admit_items(&caller, lines.len() as u64)?;
            let digest = Jobs::digest(&lines.join(&b'\n'));
            let accepted = jobs
                .submit(&caller.label, msg.idempotency_key, digest, lines)
                .await?;
            Ok(job_pb(
                JobView::of(&accepted.job, now_ms()),
                accepted.created,
            ))
        })
        .await
    }

    async fn get(
        &self,
        request: tonic::Request<pb::GetJobRequest>,
    ) -> Result<tonic::Response<pb::Job>, Status> {
        self.frame(methods::GET, request, |jobs, caller, msg| async move {
            require_id(&msg.id)?;
            let rec = jobs.get(&caller.label, &msg.id).await?;
            Ok(job_pb(JobView::of(&rec, now_ms()), false))
        })
        .await
    }

    async fn cancel(
        &self,
        request: tonic::Request<pb::CancelJobRequest>,
    ) -> Result<tonic::Response<pb::Job>, Status> {
        self.frame(methods::CANCEL, request, |jobs, caller, msg| async move {
            require_id(&msg.id)?;
            let rec = jobs.cancel(&caller.label, &msg.id).await?;
            Ok(job_pb(JobView::of(&rec, now_ms()), false))
        })
        .await
    }

    async fn delete(
        &self,
        request: tonic::Request<pb::DeleteJobRequest>,
    ) -> Result<tonic::Response<pb::DeleteJobResponse>, Status> {
        self.frame(methods::DELETE, request, |jobs, caller, msg| async move {
            require_id(&msg.id)?;
            jobs.delete(&caller.label, &msg.id).await?;
            Ok(pb::DeleteJobResponse { id: msg.id })
        })
        .await
    }

    type ResultsStream =
        std::pin::Pin<Box<dyn futures_util::Stream<Item = Result<pb::BatchResult, Status>> + Send>>;

    async fn results(
        &self,
        request: tonic::Request<pb::JobResultsRequest>,
    ) -> Result<tonic::Response<Self::ResultsStream>, Status> {
        self.frame(methods::RESULTS, request, |jobs, caller, msg| async move {
            require_id(&msg.id)?;
            let who = caller.label;
            jobs.get(&who, &msg.id).await?; // NOT_FOUND before the stream starts
            let results = jobs
                .follow(who, msg.id, msg.offset, PAGE, msg.follow)
                .flat_map(|page| {
                    let items: Vec<Result<pb::BatchResult, Status>> = match page {
                        Ok(rows) => rows
                            .iter()
                            .map(|(_, body)| Ok(stored_result_to_pb(body)))
                            .collect(),
                        Err(e) => vec![Err(to_status(&e))],
                    };
                    futures_util::stream::iter(items)
                });
            Ok(Box::pin(results) as Self::ResultsStream)
        })
        .await
    }
}
