//! Probabilistic context-free grammars over primitives (thesis Sec. 4.2.5) and their fast
//! parsers.
//!
//! [`Pcfg`] holds rules with natural-log probabilities. [`RightLinear`] recognises grammars
//! whose rules are all `A -> 'a' B` or `A -> 'a'` (the grammars Sec. 4.2.5 builds) and runs
//! them as a weighted automaton: best parse, total (inside) probability, prefix probability
//! and the next-symbol distribution in O(n x rules) time.

pub mod automaton;
pub mod binarise;
pub mod cky;
pub mod inside;
pub mod regular;
pub mod text;

pub use automaton::RightLinear;
pub use regular::Regular;

use crate::error::{PrimError, Result};
use std::collections::BTreeMap;

/// A symbol on a right-hand side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Sym {
    /// Terminal (index into [`Pcfg::terminals`]).
    T(u32),
    /// Nonterminal (index into [`Pcfg::nonterminals`]).
    N(u32),
}

/// A rule written with names: (left-hand side, [(symbol, is terminal)], probability).
pub type NamedRule = (String, Vec<(String, bool)>, f64);

/// `lhs -> rhs` with probability `exp(logp)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub lhs: u32,
    pub rhs: Vec<Sym>,
    pub logp: f64,
}

/// A PCFG: interned symbols, rules, start symbol.
#[derive(Debug, Clone, PartialEq)]
pub struct Pcfg {
    pub terminals: Vec<String>,
    pub nonterminals: Vec<String>,
    pub rules: Vec<Rule>,
    pub start: u32,
}

impl Pcfg {
    /// Builds a grammar from rules written with names: `(lhs, [(symbol, is_terminal)], p)`.
    /// The first rule's left-hand side is the start symbol unless `start` is given.
    /// Probabilities must lie in [0, 1] and sum to 1 (within 0.01, NLTK's tolerance) per
    /// left-hand side.
    pub fn from_named(rules: &[NamedRule], start: Option<&str>) -> Result<Self> {
        let mut t_index: BTreeMap<String, u32> = BTreeMap::new();
        let mut n_index: BTreeMap<String, u32> = BTreeMap::new();
        let mut terminals = Vec::new();
        let mut nonterminals = Vec::new();
        let mut intern_n = |name: &str, names: &mut Vec<String>| -> u32 {
            *n_index.entry(name.to_string()).or_insert_with(|| {
                names.push(name.to_string());
                (names.len() - 1) as u32
            })
        };
        let first = rules
            .first()
            .ok_or_else(|| PrimError::InvalidInput("a grammar needs at least one rule".into()))?;
        let start_name = start.unwrap_or(&first.0).to_string();
        let start_id = intern_n(&start_name, &mut nonterminals);
        let mut out = Vec::with_capacity(rules.len());
        for (k, (lhs, rhs, p)) in rules.iter().enumerate() {
            if !(p.is_finite() && (0.0..=1.0).contains(p)) {
                return Err(PrimError::InvalidInput(format!(
                    "rule {k} ({lhs}): probability {p} is outside [0, 1]"
                )));
            }
            let l = intern_n(lhs, &mut nonterminals);
            let mut syms = Vec::with_capacity(rhs.len());
            for (name, term) in rhs {
                if *term {
                    let id = *t_index.entry(name.clone()).or_insert_with(|| {
                        terminals.push(name.clone());
                        (terminals.len() - 1) as u32
                    });
                    syms.push(Sym::T(id));
                } else {
                    syms.push(Sym::N(intern_n(name, &mut nonterminals)));
                }
            }
            out.push(Rule {
                lhs: l,
                rhs: syms,
                logp: p.ln(),
            });
        }
        let mut sums = vec![0.0f64; nonterminals.len()];
        let mut has = vec![false; nonterminals.len()];
        for r in &out {
            sums[r.lhs as usize] += r.logp.exp();
            has[r.lhs as usize] = true;
        }
        for (i, (s, h)) in sums.iter().zip(&has).enumerate() {
            if *h && (s - 1.0).abs() > 0.01 {
                return Err(PrimError::InvalidInput(format!(
                    "the probabilities of the rules of {} sum to {s:.6}, not 1",
                    nonterminals[i]
                )));
            }
        }
        if !has[start_id as usize] {
            return Err(PrimError::InvalidInput(format!(
                "the start symbol {start_name:?} has no rule"
            )));
        }
        Ok(Self {
            terminals,
            nonterminals,
            rules: out,
            start: start_id,
        })
    }

    /// Terminal id of a token, if the grammar has it.
    pub fn terminal(&self, name: &str) -> Option<u32> {
        self.terminals
            .iter()
            .position(|t| t == name)
            .map(|i| i as u32)
    }
}
