//! Primitive tokens of a state path: the one rule that turns a per-frame state path into
//! primitive segments, shared by offline segmentation (`segment`, `transform`, the
//! approximate method) and the stream's primitive events.
//!
//! Each state has a place: the primitive it belongs to and its offset in that primitive
//! ([`NO_PRIMITIVE`] and offset 0 for a state outside every primitive). A token goes on
//! while the path stays in a state or moves to the next state of the same primitive; it ends
//! when the primitive changes or the path re-enters the primitive anywhere but at its next
//! state (a repetition of the primitive is a new token). Consecutive frames in states that
//! belong to no primitive form one token. O(T) for a path of T frames.

use crate::error::{PrimError, Result};

/// The primitive id of a state that belongs to no primitive.
pub const NO_PRIMITIVE: u32 = u32::MAX;

/// A state's place: (primitive id or [`NO_PRIMITIVE`], offset of the state in the primitive).
pub type Place = (u32, u32);

/// Whether a path that was at `prev` on one frame continues the same token at `next` on the
/// following frame: the same primitive, at the same or the next of its states.
#[inline]
pub fn continues(prev: Place, next: Place) -> bool {
    prev.0 == next.0 && (next.1 == prev.1 || next.1 == prev.1.wrapping_add(1))
}

/// One primitive token: frames `start..stop` of the path, in primitive `prim`
/// ([`NO_PRIMITIVE`] outside every primitive), entered at state `first_state`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Token {
    pub prim: u32,
    pub start: usize,
    pub stop: usize,
    pub first_state: u32,
}

/// The tokens of `path` (state ids) under `places` (one per model state).
pub fn tokenise(path: &[u32], places: &[Place]) -> Result<Vec<Token>> {
    let mut out: Vec<Token> = Vec::new();
    let mut prev: Option<Place> = None;
    for (f, &s) in path.iter().enumerate() {
        let place = *places.get(s as usize).ok_or_else(|| {
            PrimError::InvalidInput(format!(
                "state path: frame {f} is in state {s}, the model has {} states",
                places.len()
            ))
        })?;
        match (prev, out.last_mut()) {
            (Some(p), Some(tok)) if continues(p, place) => tok.stop = f + 1,
            _ => out.push(Token {
                prim: place.0,
                start: f,
                stop: f + 1,
                first_state: s,
            }),
        }
        prev = Some(place);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule as a brute force over every pair of neighbouring frames.
    fn boundaries(path: &[u32], places: &[Place]) -> Vec<usize> {
        (1..path.len())
            .filter(|&f| !continues(places[path[f - 1] as usize], places[path[f] as usize]))
            .collect()
    }

    #[test]
    fn tokens_follow_primitives_and_split_repetitions() {
        // primitive 0 = states 0, 1; primitive 1 = state 2; state 3 in none
        let places = [(0, 0), (0, 1), (1, 0), (NO_PRIMITIVE, 0)];
        let path = [0, 0, 1, 1, 0, 2, 2, 3, 3, 1];
        let toks = tokenise(&path, &places).unwrap();
        let spans: Vec<(u32, usize, usize)> =
            toks.iter().map(|t| (t.prim, t.start, t.stop)).collect();
        assert_eq!(
            spans,
            vec![
                (0, 0, 4),
                (0, 4, 5),
                (1, 5, 7),
                (NO_PRIMITIVE, 7, 9),
                (0, 9, 10)
            ]
        );
        assert_eq!(
            toks[4].first_state, 1,
            "entered in the middle: its own token"
        );
    }

    #[test]
    fn tokens_cover_the_path_and_cut_where_the_rule_does() {
        let places = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (NO_PRIMITIVE, 0)];
        let mut seed = 7u64;
        for _ in 0..200 {
            let path: Vec<u32> = (0..40)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((seed >> 33) % 6) as u32
                })
                .collect();
            let toks = tokenise(&path, &places).unwrap();
            assert_eq!(toks.first().unwrap().start, 0);
            assert_eq!(toks.last().unwrap().stop, path.len());
            assert!(toks.windows(2).all(|w| w[0].stop == w[1].start));
            let cuts: Vec<usize> = toks.iter().skip(1).map(|t| t.start).collect();
            assert_eq!(cuts, boundaries(&path, &places));
        }
    }

    #[test]
    fn a_state_the_model_lacks_is_an_error() {
        let err = tokenise(&[0, 5], &[(0, 0)]).unwrap_err();
        assert!(err.to_string().contains("frame 1 is in state 5"), "{err}");
        assert!(tokenise(&[], &[(0, 0)]).unwrap().is_empty());
    }
}
