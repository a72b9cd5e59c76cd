//! The numerical core: pure mathematics, no I/O, no async, no transport types.
//!
//! Coefficients are stored highest power first. Continuous systems are functions of `s`,
//! discrete ones of `z` with a sample time `T > 0` (see [`system::Timebase`]); delays are
//! seconds (continuous, `e^{-tau s}`) or whole samples (discrete, `z^-N`).
//! The definitions follow `docs/CONVENTIONS.md` (MATLAB where the tools
//! differ, except where stated).

// Numerical kernels index several arrays in lockstep (coefficients, states, Taylor terms);
// iterator chains would hide the formulas.
#![allow(clippy::needless_range_loop)]

pub mod analysis;
pub mod brent;
pub mod budget;
pub mod compare;
pub mod difference;
pub mod discretize;
pub mod error;
pub mod freqresp;
pub mod interconnect;
pub mod linalg;
pub mod margins;
pub mod poly;
pub mod roots;
pub mod simulate;
pub mod steady_state;
pub mod system;
pub mod timeresp;

/// Complex double.
pub type C64 = num_complex::Complex64;

pub use error::{CoreError, CoreErrorKind};
