//! A borrowed view of one observation sequence: `t` frames of dimension `d`, row-major
//! (the layout of a C-contiguous NumPy `(T, d)` array), plus input validation.

use crate::error::{PrimError, Result};

/// One sequence, row-major `t x d`.
#[derive(Debug, Clone, Copy)]
pub struct Seq<'a> {
    pub data: &'a [f64],
    pub t: usize,
    pub d: usize,
}

impl<'a> Seq<'a> {
    /// Wraps `data` as a `t x d` sequence, checking the sizes.
    pub fn new(data: &'a [f64], t: usize, d: usize) -> Result<Self> {
        if d == 0 || data.len() != t * d {
            return Err(PrimError::InvalidInput(format!(
                "a sequence of {t} frames x {d} dimensions needs {} values, got {}",
                t * d,
                data.len()
            )));
        }
        Ok(Self { data, t, d })
    }

    /// Frame `i` (length d). Panics if out of range: callers iterate `0..t`.
    #[inline]
    pub fn frame(&self, i: usize) -> &'a [f64] {
        &self.data[i * self.d..(i + 1) * self.d]
    }

    /// Rows `start..stop` as one contiguous slice.
    pub fn rows(&self, start: usize, stop: usize) -> &'a [f64] {
        &self.data[start * self.d..stop * self.d]
    }
}

/// Checks a batch of sequences before any work: each non-empty with at least `min_frames`
/// frames, one shared dimension `d`, all values finite. Errors name the sequence index.
pub fn validate(seqs: &[Seq<'_>], min_frames: usize) -> Result<usize> {
    let first = seqs.first().ok_or_else(|| {
        PrimError::InvalidInput("no sequences given: pass at least one (T, d) array".into())
    })?;
    let d = first.d;
    for (i, s) in seqs.iter().enumerate() {
        if s.d != d {
            return Err(PrimError::seq(
                i,
                format!("has dimension {} but sequence 0 has {d}; all sequences must share one dimension", s.d),
            ));
        }
        if s.t < min_frames {
            return Err(PrimError::seq(
                i,
                format!("has {} frame(s); at least {min_frames} are needed", s.t),
            ));
        }
        if let Some(pos) = s.data.iter().position(|v| !v.is_finite()) {
            return Err(PrimError::seq(
                i,
                format!(
                    "frame {} dimension {} is {} ; remove or interpolate non-finite values",
                    pos / d,
                    pos % d,
                    s.data[pos]
                ),
            ));
        }
    }
    Ok(d)
}
