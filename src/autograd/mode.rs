//! Grad mode: a per-thread switch that turns recording of ops on and off.

use std::cell::Cell;

thread_local! {
    static GRAD_ENABLED: Cell<bool> = const { Cell::new(true) };
}

/// Whether ops on this thread record their inputs for backward (on unless inside [`no_grad`]).
pub fn is_grad_enabled() -> bool {
    GRAD_ENABLED.with(Cell::get)
}

/// Runs `f` with recording off, e.g. for evaluation, target networks or an optimiser's update;
/// the previous mode is restored afterwards, also when `f` panics.
pub fn no_grad<T>(f: impl FnOnce() -> T) -> T {
    with_grad_mode(false, f)
}

/// Runs `f` with recording on, whatever the mode outside: a checkpointed segment re-runs its
/// forward this way inside the backward pass, which otherwise records nothing.
pub(crate) fn enable_grad<T>(f: impl FnOnce() -> T) -> T {
    with_grad_mode(true, f)
}

fn with_grad_mode<T>(enabled: bool, f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            GRAD_ENABLED.with(|g| g.set(self.0));
        }
    }
    let _restore = Restore(GRAD_ENABLED.with(|g| g.replace(enabled)));
    f()
}
