//! Assignments (docs/PLATFORMS.md for the platform modes).

pub mod platform;
