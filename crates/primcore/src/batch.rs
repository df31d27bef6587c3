//! Work over many sequences in parallel (rayon), with results in input order and identical
//! to the serial loop: every item is computed by the same code, independently of the others,
//! so neither the thread count nor the schedule changes a bit of the output.

use crate::error::Result;
use crate::interrupt::{check, Interrupt};
use rayon::prelude::*;

/// `f(i)` for every i in 0..n, in parallel, in order; stops at the first error (the error of
/// the lowest index among those computed is returned) or when `stop` says so.
pub fn par_map<T, F>(n: usize, f: F, stop: &dyn Interrupt) -> Result<Vec<T>>
where
    T: Send,
    F: Fn(usize) -> Result<T> + Sync + Send,
{
    if n <= 1 || rayon::current_num_threads() <= 1 {
        return (0..n)
            .map(|i| {
                check(stop)?;
                f(i)
            })
            .collect();
    }
    (0..n)
        .into_par_iter()
        .map(|i| {
            check(stop)?;
            f(i)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interrupt::Never;

    #[test]
    fn parallel_equals_serial_and_keeps_the_order() {
        let f = |i: usize| -> Result<f64> { Ok((i as f64).sqrt().sin()) };
        let par = par_map(1000, f, &Never).unwrap();
        let ser: Vec<f64> = (0..1000).map(|i| f(i).unwrap()).collect();
        assert_eq!(par, ser);
        let err = par_map(
            100,
            |i| {
                if i == 37 {
                    Err(crate::PrimError::seq(i, "bad"))
                } else {
                    Ok(i)
                }
            },
            &Never,
        );
        assert!(err.is_err());
    }
}
