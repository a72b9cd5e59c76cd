//! A work budget for one computation: heavy loops of the core charge units (about one
//! complex rational evaluation each) and fail with a `NotComputable` error once the budget
//! set by the caller is spent, so no input can keep a thread busy past its time budget.
//! Without a budget set (the default) nothing is limited. Thread-local, so concurrent
//! computations on other threads have their own.

use std::cell::Cell;

use super::CoreError;

thread_local! {
    static LEFT: Cell<u64> = const { Cell::new(u64::MAX) };
}

/// Runs `f` with `units` of work available on this thread (restored afterwards).
pub fn scoped<R>(units: u64, f: impl FnOnce() -> R) -> R {
    let before = LEFT.with(|l| l.replace(units));
    let r = f();
    LEFT.with(|l| l.set(before));
    r
}

/// Spends `units`; fails once the budget is exhausted.
pub fn charge(units: u64) -> Result<(), CoreError> {
    LEFT.with(|l| {
        let left = l.get();
        if left == u64::MAX {
            return Ok(());
        }
        if left < units {
            l.set(0);
            return Err(CoreError::not_computable(
                "the computation exceeds its work budget for this input (configurable: max_work); reduce the horizon, the points or the delay",
            ));
        }
        l.set(left - units);
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_runs_out_and_is_restored() {
        assert!(charge(10).is_ok());
        scoped(5, || {
            assert!(charge(3).is_ok());
            assert!(charge(3).is_err());
        });
        assert!(charge(1_000_000).is_ok());
    }
}
