//! The one integration-test binary (one link on 2 cores): fixtures, validation, properties, CLI, gRPC, plots.

mod accuracy;
mod assignment;
mod cli;
mod compare;
mod course;
mod fixtures;
mod fuzz;
mod grading;
mod grpc;
mod http;
mod jobs;
mod openapi;
mod platforms;
mod plot;
mod properties;
mod security;
mod simulate;
mod stream;
mod validation;

/// Proptest cases: `PROPTEST_CASES` when set (CI bounds the fuzz run with it), else `default`.
pub fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
