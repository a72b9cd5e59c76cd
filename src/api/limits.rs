//! Limits every request is checked against before any work is done. All are configurable
//! (flags / `PULSO_*` environment, see `config`); the defaults are documented in the README.

/// Request-size and work limits.
#[derive(Clone, Debug, PartialEq, Eq)]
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
    /// Maximum number of students of one graded class (submissions plus roster-only
    /// students); larger classes are a 413.
    pub max_students: usize,
    /// `POST /v1/assignments/grade` grades a class of more students than this as a job of
    /// the server's job engine (202 + Location, one `grade_student` item per student), so
    /// no request holds a connection for the whole class; a server without jobs grades it
    /// at once (up to `max_students`).
    pub max_sync_students: usize,
    /// Maximum number of problems of an assignment.
    pub max_problems: usize,
    /// Maximum number of variables of one assignment problem.
    pub max_variables: usize,
    /// Maximum number of values of one assignment variable (a list's length, a grid's
    /// points).
    pub max_variable_values: usize,
    /// Work budget of one computation, in units of about one floating-point operation
    /// (the default 3e8 is about a second of the costliest loops on one core; every public fixture needs under 3e7); beyond it the request is a 422.
    pub max_work: u64,
}

impl Limits {
    /// The defaults: the one source of the library's defaults and of the CLI's
    /// (`config::LimitArgs` reads its `default_value_t` from here).
    pub const DEFAULT: Limits = Limits {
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
        max_students: 5_000,
        max_sync_students: 200,
        max_problems: 100,
        max_variables: 20,
        max_variable_values: 1_000,
        max_work: 300_000_000,
    };
}

impl Default for Limits {
    fn default() -> Self {
        Limits::DEFAULT
    }
}
