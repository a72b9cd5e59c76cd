//! The one integration-test binary (one link on 2 cores): fixtures, validation, properties, CLI, gRPC.

mod cli;
mod compare;
mod fixtures;
mod grpc;
mod properties;
mod validation;
