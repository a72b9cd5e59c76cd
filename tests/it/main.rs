//! The one integration-test binary (one link on 2 cores): fixtures, validation, properties, CLI.

mod cli;
mod compare;
mod fixtures;
mod properties;
mod validation;
