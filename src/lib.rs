//! pulso: analysis of sampled-data control systems.
//!
//! ```text
//! HTTP/JSON (axum) ─┐
//! gRPC (tonic)     ─┤                         ┌─> core::discretize / interconnect / margins / timeresp
//! pulso batch CLI  ─┼─> api::execute(Request) ┤
//! jobs worker      ─┘   (validate → dispatch) └─> Response | ApiError{kind, message, field}
//! ```
//!
//! [`core`] is pure mathematics; [`api`] holds the transport-neutral requests, responses,
//! validation and the one dispatch every door calls; [`grpc`] is the gRPC door (tonic).

pub mod access;
pub mod alloc;
pub mod api;
pub mod assignment;
pub mod cli;
pub mod config;
pub mod core;
pub mod error;
pub mod grpc;
pub mod http;
pub mod jobs;
pub mod plot;
pub mod server;
pub mod service;
pub mod telemetry;
