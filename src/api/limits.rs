//! Limits every request is checked against before any work is done. All are configurable
//! (flags / `PULSO_*` environment, see `config`); the defaults are documented in the README.

/// Request-size and work limits.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Maximum order (denominator degree, states, poles) of any input system.
    pub max_order: usize,
    /// Maximum number of points of a time or frequency response.
    pub max_points: usize,
    /// Maximum number of items in a synchronous batch.
    pub max_batch: usize,
    /// Maximum length of an `expr` in characters.
    pub max_expr_len: usize,
    /// Maximum nesting depth of an `expr`.
    pub max_expr_depth: usize,
    /// Maximum discrete delay in samples (also `z^-N` in expressions).
    pub max_delay_samples: usize,
    /// Maximum `n_samples` of `analyze`.
    pub max_impulse_samples: usize,
    /// Maximum Padé order for delays in continuous loops.
    pub max_pade_order: usize,
    /// Maximum number of given frequencies of a `frequency` request.
    pub max_frequencies: usize,
    /// Maximum `order` of a `monomial` input of `simulate` (`t^i/i!`; each order adds a
    /// state to the exact simulation).
    pub max_monomial_order: usize,
    /// Work budget of one computation, in units of about one floating-point operation
    /// (the default 3e8 is about a second of the costliest loops on one core; every public fixture needs under 3e7); beyond it the request is a 422.
    pub max_work: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_order: 64,
            max_points: 100_000,
            max_batch: 10_000,
            max_expr_len: 10_000,
            max_expr_depth: 200,
            max_delay_samples: 100_000,
            max_impulse_samples: 100_000,
            max_pade_order: 10,
            max_frequencies: 100_000,
            max_monomial_order: 20,
            max_work: 300_000_000,
        }
    }
}
