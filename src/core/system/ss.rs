//! State-space form `x' = A x + b u`, `y = c x + d u` (SISO).

use crate::core::linalg::{Mat, Vector};

/// A SISO state-space model (`a` n×n, `b` n×1, `c` 1×n stored as a vector, `d` scalar).
#[derive(Clone, Debug, PartialEq)]
pub struct Ss {
    /// State matrix.
    pub a: Mat,
    /// Input vector.
    pub b: Vector,
    /// Output row, stored as a column vector.
    pub c: Vector,
    /// Feedthrough.
    pub d: f64,
}

impl Ss {
    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }
}
