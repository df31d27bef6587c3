//! primcore: the numeric engine of `primitives` (no Python here).
//!
//! One module per step of the thesis (Ch. 4 and 5):
//! [`covering`] (Alg. 5.1.1), [`kl`] (Eq. 4.1–4.2), [`hmm`] (Sec. 4.2.1), [`merge`]
//! (Sec. 4.2.2–4.2.3, Eq. 5.3–5.4), [`decode`] (Sec. 4.2.4, 5.5) over batched
//! [`emission`] densities, [`lcs`] and
//! [`primitives`] (Sec. 4.2.4, Fig. 4.3), with [`defaults`] deriving unset parameters from
//! the data and [`fit`] running the whole pipeline; [`profile`] pools the demonstrations of
//! one type (Sec. 4.2.2) into one chain of states trained on all of them.
#![cfg_attr(test, allow(clippy::unwrap_used, clippy::expect_used))]

pub mod batch;
pub mod behaviours;
pub mod consolidate;
pub mod covering;
pub mod decode;
pub mod defaults;
pub mod despike;
pub mod emission;
pub mod error;
pub mod fit;
pub mod fuzzing;
pub mod gaussian;
pub mod grammar;
pub mod hmm;
pub mod interrupt;
pub mod kl;
pub mod lcs;
pub mod merge;
pub mod pool;
pub mod primitives;
pub mod profile;
pub mod recognise;
pub mod rng;
pub mod seq;
pub mod serial;
pub mod stream;
pub mod tokens;
pub mod types;

pub use error::{PrimError, Result};
