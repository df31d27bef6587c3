//! The binarised form both general parsers work on ([`super::cky`] for the best parse,
//! [`super::inside`] for total and prefix probabilities): every rule becomes lexical
//! (`A -> 'a'`), unary (`A -> B`) or binary (`A -> B C`). A rule `A -> X1 ... Xk` becomes
//! `A -> X1 H1, H1 -> X2 H2, ..., H -> X(k-1) Xk` with helpers `H` of probability 1, and a
//! terminal inside a longer rule gets a pre-terminal helper `T_a -> 'a'`. Helpers are
//! numbered after the original nonterminals (`>= n_orig`), so parsers can splice them out of
//! trees. Rules of probability 0 are dropped.

use super::{Pcfg, Sym};
use crate::error::{PrimError, Result};

/// Most nonterminals (original and helpers) a general grammar may have: the parsers keep
/// tables over them.
pub const MAX_NONTERMINALS: usize = 4096;

/// A grammar in binary form (ln probabilities).
#[derive(Debug, Clone)]
pub struct Binarised {
    /// Nonterminals, helpers included.
    pub n: usize,
    pub n_orig: usize,
    /// Per terminal: (A, ln p) of the rules `A -> 'a'`.
    pub lexical: Vec<Vec<(u32, f64)>>,
    /// (A, B, C, ln p) of `A -> B C`.
    pub binary: Vec<(u32, u32, u32, f64)>,
    /// (A, B, ln p) of `A -> B`.
    pub unary: Vec<(u32, u32, f64)>,
    pub start: u32,
}

/// Binarises `g`; empty right-hand sides and grammars beyond [`MAX_NONTERMINALS`] are errors.
pub fn binarise(g: &Pcfg) -> Result<Binarised> {
    let n_orig = g.nonterminals.len();
    let mut n = n_orig;
    let mut lexical: Vec<Vec<(u32, f64)>> = vec![Vec::new(); g.terminals.len()];
    let mut binary = Vec::new();
    let mut unary: Vec<(u32, u32, f64)> = Vec::new();
    let mut preterminal: Vec<Option<u32>> = vec![None; g.terminals.len()];
    if n > MAX_NONTERMINALS {
        return Err(too_many());
    }
    for r in &g.rules {
        if r.logp == f64::NEG_INFINITY {
            continue;
        }
        match r.rhs.as_slice() {
            [] => {
                return Err(PrimError::InvalidInput(format!(
                    "rule of {} has an empty right-hand side",
                    g.nonterminals[r.lhs as usize]
                )))
            }
            [Sym::T(a)] => lexical[*a as usize].push((r.lhs, r.logp)),
            [Sym::N(b)] => unary.push((r.lhs, *b, r.logp)),
            rhs => {
                let mut ids = Vec::with_capacity(rhs.len());
                for s in rhs {
                    ids.push(match *s {
                        Sym::N(b) => b,
                        Sym::T(a) => *preterminal[a as usize].get_or_insert_with(|| {
                            let id = n as u32;
                            n += 1;
                            lexical[a as usize].push((id, 0.0));
                            id
                        }),
                    });
                }
                let mut lhs = r.lhs;
                let mut lp = r.logp;
                for &x in &ids[..ids.len() - 2] {
                    let h = n as u32;
                    n += 1;
                    binary.push((lhs, x, h, lp));
                    lhs = h;
                    lp = 0.0;
                }
                binary.push((lhs, ids[ids.len() - 2], ids[ids.len() - 1], lp));
            }
        }
        if n > MAX_NONTERMINALS {
            return Err(too_many());
        }
    }
    Ok(Binarised {
        n,
        n_orig,
        lexical,
        binary,
        unary,
        start: g.start,
    })
}

fn too_many() -> PrimError {
    PrimError::ResourceLimit(format!(
        "the grammar needs more than {MAX_NONTERMINALS} nonterminals after binarisation; split it"
    ))
}
