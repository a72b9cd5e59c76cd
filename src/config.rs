//! Every address, limit and timeout, from flags and `PULSO_*` environment variables
//! (flags win). The defaults are documented in the README's configuration table.

use std::net::SocketAddr;
use std::time::Duration;

use clap::{Args, ValueEnum};

use crate::api::Limits;
use crate::http::HttpSettings;
use crate::service::ServiceConfig;

/// Request limits (shared by `serve` and `batch`).
#[derive(Args, Debug, Clone)]
pub struct LimitArgs {
    /// Maximum order (denominator degree, poles, states) of an input system.
    #[arg(long, env = "PULSO_MAX_ORDER", default_value_t = Limits::DEFAULT.max_order)]
    pub max_order: usize,
    /// Maximum points of a time or frequency response.
    #[arg(long, env = "PULSO_MAX_POINTS", default_value_t = Limits::DEFAULT.max_points)]
    pub max_points: usize,
    /// Maximum items of a synchronous batch.
    #[arg(long, env = "PULSO_MAX_BATCH", default_value_t = Limits::DEFAULT.max_batch)]
    pub max_batch: usize,
    /// Maximum length of an expression (characters).
    #[arg(long, env = "PULSO_MAX_EXPR_LEN", default_value_t = Limits::DEFAULT.max_expr_len)]
    pub max_expr_len: usize,
    /// Maximum nesting depth of an expression.
    #[arg(long, env = "PULSO_MAX_EXPR_DEPTH", default_value_t = Limits::DEFAULT.max_expr_depth)]
    pub max_expr_depth: usize,
    /// Maximum discrete delay in samples.
    #[arg(long, env = "PULSO_MAX_DELAY_SAMPLES", default_value_t = Limits::DEFAULT.max_delay_samples)]
    pub max_delay_samples: usize,
    /// Maximum given frequencies of a frequency request.
    #[arg(long, env = "PULSO_MAX_FREQUENCIES", default_value_t = Limits::DEFAULT.max_frequencies)]
    pub max_frequencies: usize,
    /// Maximum n_samples of analyze.
    #[arg(long, env = "PULSO_MAX_IMPULSE_SAMPLES", default_value_t = Limits::DEFAULT.max_impulse_samples)]
    pub max_impulse_samples: usize,
    /// Maximum Padé order for delays in continuous loops.
    #[arg(long, env = "PULSO_MAX_PADE_ORDER", default_value_t = Limits::DEFAULT.max_pade_order)]
    pub max_pade_order: usize,
    /// Maximum order of a monomial input of simulate (t^i/i!).
    #[arg(long, env = "PULSO_MAX_MONOMIAL_ORDER", default_value_t = Limits::DEFAULT.max_monomial_order)]
    pub max_monomial_order: usize,
    /// Maximum students of one graded class (assignments).
    #[arg(long, env = "PULSO_MAX_STUDENTS", default_value_t = Limits::DEFAULT.max_students)]
    pub max_students: usize,
    /// Classes with more students than this are graded as a job (HTTP 202 + Location) when the server runs jobs.
    #[arg(long, env = "PULSO_MAX_SYNC_STUDENTS", default_value_t = Limits::DEFAULT.max_sync_students)]
    pub max_sync_students: usize,
    /// Maximum problems of an assignment.
    #[arg(long, env = "PULSO_MAX_PROBLEMS", default_value_t = Limits::DEFAULT.max_problems)]
    pub max_problems: usize,
    /// Maximum variables of one assignment problem.
    #[arg(long, env = "PULSO_MAX_VARIABLES", default_value_t = Limits::DEFAULT.max_variables)]
    pub max_variables: usize,
    /// Maximum values of one assignment variable (list length or grid points).
    #[arg(long, env = "PULSO_MAX_VARIABLE_VALUES", default_value_t = Limits::DEFAULT.max_variable_values)]
    pub max_variable_values: usize,
    /// Work budget of one computation (the default 3e8 is about a second of the costliest loops; the public fixtures need under 3e7).
    #[arg(long, env = "PULSO_MAX_WORK", default_value_t = Limits::DEFAULT.max_work)]
    pub max_work: u64,
}

impl LimitArgs {
    /// The limits.
    pub fn limits(&self) -> Limits {
        Limits {
            max_order: self.max_order,
            max_points: self.max_points,
            max_batch: self.max_batch,
            max_expr_len: self.max_expr_len,
            max_expr_depth: self.max_expr_depth,
            max_delay_samples: self.max_delay_samples,
            max_impulse_samples: self.max_impulse_samples,
            max_pade_order: self.max_pade_order,
            max_frequencies: self.max_frequencies,
            max_monomial_order: self.max_monomial_order,
            max_students: self.max_students,
            max_sync_students: self.max_sync_students,
            max_problems: self.max_problems,
            max_variables: self.max_variables,
            max_variable_values: self.max_variable_values,
            max_work: self.max_work,
        }
    }
}

/// Log line format.
#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

/// `pulso serve`.
#[derive(Args, Debug, Clone)]
pub struct ServeArgs {
    /// HTTP listen address.
    #[arg(long, env = "PULSO_HTTP_ADDR", default_value = "127.0.0.1:8080")]
    pub http_addr: SocketAddr,
    /// gRPC listen address.
    #[arg(long, env = "PULSO_GRPC_ADDR", default_value = "127.0.0.1:50051")]
    pub grpc_addr: SocketAddr,
    /// Largest accepted HTTP body in bytes.
    #[arg(long, env = "PULSO_MAX_BODY_BYTES", default_value_t = 8 * 1024 * 1024)]
    pub max_body_bytes: usize,
    /// Time budget of one computation (ms).
    #[arg(long, env = "PULSO_COMPUTE_TIMEOUT_MS", default_value_t = 10_000)]
    pub compute_timeout_ms: u64,
    /// Time budget of one synchronous batch (ms).
    #[arg(long, env = "PULSO_BATCH_TIMEOUT_MS", default_value_t = 120_000)]
    pub batch_timeout_ms: u64,
    /// Most computations in flight; beyond, 503 / UNAVAILABLE with Retry-After.
    #[arg(long, env = "PULSO_MAX_CONCURRENCY", default_value_t = 256)]
    pub max_concurrency: usize,
    /// Threads of the async runtime serving the connections (0 = one per core).
    #[arg(long, env = "PULSO_IO_THREADS", default_value_t = 0)]
    pub io_threads: usize,
    /// Threads of the compute pool (0 = one per core).
    #[arg(long, env = "PULSO_COMPUTE_THREADS", default_value_t = 0)]
    pub compute_threads: usize,
    /// Time in-flight requests get to finish after SIGTERM/SIGINT (s).
    #[arg(long, env = "PULSO_DRAIN_SECONDS", default_value_t = 10)]
    pub drain_seconds: u64,
    /// Time a client gets to send its request headers, also the keep-alive idle limit (s).
    #[arg(long, env = "PULSO_HEADER_TIMEOUT_SECONDS", default_value_t = 10)]
    pub header_timeout_seconds: u64,
    /// Time a client gets to send its request body (s).
    #[arg(long, env = "PULSO_BODY_TIMEOUT_SECONDS", default_value_t = 30)]
    pub body_timeout_seconds: u64,
    /// Log format (RUST_LOG sets the filter).
    #[arg(long, env = "PULSO_LOG_FORMAT", value_enum, default_value = "text")]
    pub log_format: LogFormat,
    /// Request limits.
    #[command(flatten)]
    pub limits: LimitArgs,
    #[command(flatten)]
    pub jobs: JobArgs,
    #[command(flatten)]
    pub access: AccessArgs,
}

/// API keys and rate limits.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct AccessArgs {
    /// A file of API keys, one `label:hex-sha256` per line (`pulso new-key LABEL` makes
    /// one). When given, every /v1 request and gRPC call needs `Authorization: Bearer KEY`.
    #[arg(long, env = "PULSO_API_KEYS_FILE")]
    pub api_keys_file: Option<std::path::PathBuf>,
    /// With keys on: the label whose key `/metrics` requires (unset: /metrics stays open).
    #[arg(long, env = "PULSO_METRICS_KEY_LABEL")]
    pub metrics_key_label: Option<String>,
    /// Requests per second per caller (key, or client address without keys); 0 = no limit.
    #[arg(long, env = "PULSO_RATE_LIMIT_RPS", default_value_t = 0.0)]
    pub rate_limit_rps: f64,
    /// Burst of requests per caller (default: one second's worth).
    #[arg(long, env = "PULSO_RATE_LIMIT_BURST", default_value_t = 0.0)]
    pub rate_limit_burst: f64,
    /// Batch and job items per second per caller; 0 = no limit.
    #[arg(long, env = "PULSO_ITEM_RATE_LIMIT", default_value_t = 0.0)]
    pub item_rate_limit: f64,
    /// Burst of items per caller (default: one second's worth).
    #[arg(long, env = "PULSO_ITEM_RATE_BURST", default_value_t = 0.0)]
    pub item_rate_burst: f64,
}

impl AccessArgs {
    /// The access policy (reads the keys file).
    pub fn access(&self) -> Result<crate::access::Access, String> {
        let keys = match &self.api_keys_file {
            Some(p) => Some(crate::access::ApiKeys::load(p)?),
            None => None,
        };
        for (name, v) in [
            ("rate-limit-rps", self.rate_limit_rps),
            ("rate-limit-burst", self.rate_limit_burst),
            ("item-rate-limit", self.item_rate_limit),
            ("item-rate-burst", self.item_rate_burst),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("--{name} must be a number >= 0 (got {v})"));
            }
        }
        Ok(crate::access::Access::new(crate::access::AccessConfig {
            keys,
            metrics_label: self.metrics_key_label.clone(),
            requests_per_second: self.rate_limit_rps,
            request_burst: self.rate_limit_burst,
            items_per_second: self.item_rate_limit,
            item_burst: self.item_rate_burst,
        }))
    }
}

/// Settings of the async jobs.
#[derive(clap::Args, Clone, Debug)]
pub struct JobArgs {
    /// Where jobs live: `sqlite` (a file under --data-dir), `memory` (lost at exit) or a
    /// `postgres://user:password@host:port/db` URL shared by replicas.
    #[arg(long, env = "PULSO_JOB_STORE", default_value = "sqlite")]
    pub job_store: String,
    /// The directory of the SQLite job store.
    #[arg(long, env = "PULSO_DATA_DIR", default_value = "./data")]
    pub data_dir: std::path::PathBuf,
    /// Seconds finished jobs and their results are kept.
    #[arg(long, env = "PULSO_JOB_RETENTION_SECONDS", default_value_t = 86_400)]
    pub job_retention_seconds: u64,
    /// Items per job.
    #[arg(long, env = "PULSO_MAX_JOB_ITEMS", default_value_t = 100_000)]
    pub max_job_items: usize,
    /// Bytes of one job submission.
    #[arg(long, env = "PULSO_MAX_JOB_BODY_BYTES", default_value_t = 256 * 1024 * 1024)]
    pub max_job_body_bytes: usize,
    /// Items waiting or running (all jobs) before submissions get 429.
    #[arg(long, env = "PULSO_MAX_QUEUED_ITEMS", default_value_t = 1_000_000)]
    pub max_queued_items: u64,
    /// Jobs waiting or running before submissions get 429.
    #[arg(long, env = "PULSO_MAX_QUEUED_JOBS", default_value_t = 1_000)]
    pub max_queued_jobs: u64,
    /// With API keys: jobs one key may have waiting or running.
    #[arg(long, env = "PULSO_MAX_QUEUED_JOBS_PER_KEY", default_value_t = 100)]
    pub max_queued_jobs_per_key: u64,
    /// With API keys: items one key may have waiting or running.
    #[arg(
        long,
        env = "PULSO_MAX_QUEUED_ITEMS_PER_KEY",
        default_value_t = 250_000
    )]
    pub max_queued_items_per_key: u64,
    /// Chunk workers in this process.
    #[arg(long, env = "PULSO_JOB_WORKERS", default_value_t = 2)]
    pub job_workers: usize,
    /// Items per chunk (the unit of claiming and of a result write).
    #[arg(long, env = "PULSO_JOB_CHUNK_ITEMS", default_value_t = 256)]
    pub job_chunk_items: usize,
    /// Seconds of a chunk lease (renewed while it runs; a dead worker's chunk re-runs
    /// after it).
    #[arg(long, env = "PULSO_JOB_LEASE_SECONDS", default_value_t = 15)]
    pub job_lease_seconds: u64,
    /// Milliseconds between deletions of expired jobs.
    #[arg(long, env = "PULSO_JOB_JANITOR_MS", default_value_t = 60_000)]
    pub job_janitor_ms: u64,
}

impl JobArgs {
    /// The job-system settings.
    pub fn config(&self) -> Result<crate::jobs::JobsConfig, String> {
        Ok(crate::jobs::JobsConfig {
            store: crate::jobs::StoreSpec::parse(&self.job_store, &self.data_dir)?,
            retention: Duration::from_secs(self.job_retention_seconds),
            max_items: self.max_job_items.max(1),
            max_body_bytes: self.max_job_body_bytes.max(1),
            max_queued_items: self.max_queued_items,
            max_queued_jobs: self.max_queued_jobs,
            max_queued_jobs_per_key: self.max_queued_jobs_per_key,
            max_queued_items_per_key: self.max_queued_items_per_key,
            workers: self.job_workers.max(1),
            chunk_items: self.job_chunk_items.clamp(1, 100_000),
            lease: Duration::from_secs(self.job_lease_seconds.max(1)),
            janitor_interval: Duration::from_millis(self.job_janitor_ms.max(10)),
            poll_interval: Duration::from_millis(250),
        })
    }
}

impl ServeArgs {
    /// The shared-service settings.
    pub fn service_config(&self) -> ServiceConfig {
        ServiceConfig {
            limits: self.limits.limits(),
            max_concurrency: self.max_concurrency,
            compute_timeout: Duration::from_millis(self.compute_timeout_ms),
            batch_timeout: Duration::from_millis(self.batch_timeout_ms),
            compute_threads: self.compute_threads,
        }
    }

    /// The HTTP door settings.
    pub fn http_settings(&self) -> HttpSettings {
        HttpSettings {
            max_body_bytes: self.max_body_bytes,
            body_timeout: Duration::from_secs(self.body_timeout_seconds),
        }
    }

    /// Defaults with both listeners on ephemeral loopback ports (tests).
    pub fn ephemeral() -> ServeArgs {
        use clap::Parser;
        #[derive(Parser)]
        struct Wrap {
            #[command(flatten)]
            serve: ServeArgs,
        }
        let mut a = Wrap::parse_from(["pulso"]).serve;
        a.http_addr = SocketAddr::from(([127, 0, 0, 1], 0));
        a.grpc_addr = SocketAddr::from(([127, 0, 0, 1], 0));
        a.jobs.job_store = "memory".into();
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CLI's defaults are the library's: a server started with no flags runs with
    /// `Limits::default()` and `ServiceConfig::default()`.
    #[test]
    fn cli_defaults_are_the_library_defaults() {
        let args = ServeArgs::ephemeral();
        assert_eq!(args.limits.limits(), Limits::default());
        let (cli, lib) = (args.service_config(), ServiceConfig::default());
        assert_eq!(cli.limits, lib.limits);
        assert_eq!(cli.max_concurrency, lib.max_concurrency);
        assert_eq!(cli.compute_timeout, lib.compute_timeout);
        assert_eq!(cli.batch_timeout, lib.batch_timeout);
        assert_eq!(cli.compute_threads, lib.compute_threads);
    }
}
