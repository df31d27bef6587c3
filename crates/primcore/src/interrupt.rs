//! Cooperative cancellation of long computations (Ctrl-C from Python).
//!
//! primcore knows nothing of Python: long loops ask an [`Interrupt`] between units of work
//! (a sequence, an action piece) and stop with [`crate::PrimError::Interrupted`]. The bindings
//! implement it with `check_signals`; [`Never`] is the default.

/// Something long loops can ask whether to stop.
pub trait Interrupt: Sync {
    fn interrupted(&self) -> bool;
}

/// Never interrupts.
pub struct Never;

impl Interrupt for Never {
    fn interrupted(&self) -> bool {
        false
    }
}

/// `Err(Interrupted)` when the computation should stop.
pub fn check(i: &dyn Interrupt) -> crate::Result<()> {
    if i.interrupted() {
        Err(crate::PrimError::Interrupted)
    } else {
        Ok(())
    }
}
