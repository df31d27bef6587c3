//! Right-linear grammars as weighted automata.
//!
//! A nonterminal is an automaton state; `A -> 'a' B [p]` is a transition A --a--> B and
//! `A -> 'a' [p]` a transition into the final state. Parsing n tokens costs O(n x R) for R
//! rules (only the rules of the live states are touched), and the best parse keeps one
//! back-pointer per live state per token: O(n x live states) memory, at most O(n x N).

use super::{Pcfg, Rule, Sym};
use crate::error::{PrimError, Result};

/// One parse step: the nonterminal expanded and whether the derivation ended there.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub nonterminal: u32,
    pub terminal: u32,
}

/// A right-linear grammar compiled for parsing.
#[derive(Debug, Clone)]
pub struct RightLinear {
    /// Per nonterminal and terminal: (next nonterminal or None for the end, ln p).
    arcs: Vec<Vec<(u32, Option<u32>, f64)>>,
    start: u32,
    n_nonterminals: usize,
    n_terminals: usize,
    /// ln of the probability that a derivation in each state ends (1 for a consistent
    /// grammar; less where derivations can go on forever), for next-symbol distributions.
    completion: Vec<f64>,
}

/// The best derivation of a token string.
#[derive(Debug, Clone, PartialEq)]
pub struct BestParse {
    pub logprob: f64,
    /// The nonterminal expanded at every token (the first is the start symbol).
    pub nonterminals: Vec<u32>,
}

/// ln(e^a + e^b), exact at -inf.
pub(crate) fn logsumexp2(a: f64, b: f64) -> f64 {
    if a == f64::NEG_INFINITY {
        return b;
    }
    if b == f64::NEG_INFINITY {
        return a;
    }
    let m = a.max(b);
    m + ((a - m).exp() + (b - m).exp()).ln()
}

/// ln of the probability that a derivation ends, per state: the least solution of
/// c(a) = sum over arcs a -> b of p c(b) (c(end) = 1), by Gauss-Seidel sweeps from zero, which
/// increase to it (one sweep per state on a path for acyclic automata, geometrically fast
/// when every cycle can be left). Stops when no value moves by more than 1e-15, or after
/// about 10^8 arc updates.
fn completion(arcs: &[Vec<(u32, Option<u32>, f64)>]) -> Vec<f64> {
    let n = arcs.len();
    let mut c = vec![0.0f64; n]; // linear probabilities, in [0, 1]
    let n_arcs: usize = arcs.iter().map(Vec::len).sum::<usize>().max(1);
    let max_sweeps = (100_000_000 / n_arcs).clamp(2, 100_000);
    for _ in 0..max_sweeps {
        let mut moved = 0.0f64;
        for a in (0..n).rev() {
            let v: f64 = arcs[a]
                .iter()
                .map(|&(_, b, lp)| lp.exp() * b.map_or(1.0, |b| c[b as usize]))
                .sum::<f64>()
                .min(1.0);
            moved = moved.max(v - c[a]);
            c[a] = v;
        }
        if moved <= 1e-15 {
            break;
        }
    }
    c.into_iter().map(f64::ln).collect()
}

impl RightLinear {
    /// Compiles `g` if every rule is `A -> 'a' B` or `A -> 'a'`; `None` otherwise.
    pub fn new(g: &Pcfg) -> Option<Self> {
        let n = g.nonterminals.len();
        let mut arcs: Vec<Vec<(u32, Option<u32>, f64)>> = vec![Vec::new(); n];
        for Rule { lhs, rhs, logp } in &g.rules {
            let arc = match rhs.as_slice() {
                [Sym::T(a)] => (*a, None),
                [Sym::T(a), Sym::N(b)] => (*a, Some(*b)),
                _ => return None,
            };
            if *logp > f64::NEG_INFINITY {
                arcs[*lhs as usize].push((arc.0, arc.1, *logp));
            }
        }
        Some(Self::from_arcs(arcs, g.start, g.terminals.len()))
    }

    /// An automaton given by its arcs: per state, (terminal, next state or None for the end,
    /// ln p). States are numbered from 0; `start` is the initial one.
    pub(crate) fn from_arcs(
        mut arcs: Vec<Vec<(u32, Option<u32>, f64)>>,
        start: u32,
        n_terminals: usize,
    ) -> Self {
        for a in &mut arcs {
            a.sort_by_key(|x| x.0);
        }
        Self {
            n_nonterminals: arcs.len(),
            completion: completion(&arcs),
            arcs,
            start,
            n_terminals,
        }
    }

    fn check_tokens(&self, tokens: &[u32]) -> Result<()> {
        match tokens.iter().find(|&&t| t as usize >= self.n_terminals) {
            Some(t) => Err(PrimError::InvalidInput(format!(
                "token id {t} is not a terminal of the grammar"
            ))),
            None => Ok(()),
        }
    }

    /// Best (Viterbi) derivation of `tokens`; `None` when the string is not in the language.
    pub fn best(&self, tokens: &[u32]) -> Result<Option<BestParse>> {
        self.check_tokens(tokens)?;
        if tokens.is_empty() {
            return Ok(None);
        }
        let n = self.n_nonterminals;
        let mut score = vec![f64::NEG_INFINITY; n];
        let mut next = vec![f64::NEG_INFINITY; n];
        let mut live = vec![self.start as usize];
        score[self.start as usize] = 0.0;
        // back[i] lists (nonterminal expecting token i+1, the one that expanded token i)
        let mut back: Vec<Vec<(u32, u32)>> = Vec::with_capacity(tokens.len());
        let mut from = vec![u32::MAX; n];
        let mut end_best = (f64::NEG_INFINITY, u32::MAX);
        let last = tokens.len() - 1;
        for (i, &tok) in tokens.iter().enumerate() {
            let mut touched = Vec::new();
            for &a in &live {
                for &(t, b, lp) in &self.arcs[a] {
                    if t != tok {
                        continue;
                    }
                    let v = score[a] + lp;
                    match b {
                        None if i == last && v > end_best.0 => end_best = (v, a as u32),
                        None => {}
                        Some(b) => {
                            let b = b as usize;
                            if next[b] == f64::NEG_INFINITY {
                                touched.push(b);
                            }
                            if v > next[b] {
                                next[b] = v;
                                from[b] = a as u32;
                            }
                        }
                    }
                }
            }
            for &a in &live {
                score[a] = f64::NEG_INFINITY;
            }
            touched.sort_unstable();
            back.push(touched.iter().map(|&b| (b as u32, from[b])).collect());
            for &b in &touched {
                score[b] = next[b];
                next[b] = f64::NEG_INFINITY;
            }
            live = touched;
            if live.is_empty() && i < last {
                return Ok(None);
            }
        }
        if end_best.0 == f64::NEG_INFINITY {
            return Ok(None);
        }
        // trace back: the expander of the last token, then its predecessors
        let mut nts = vec![0u32; tokens.len()];
        nts[last] = end_best.1;
        for i in (0..last).rev() {
            let cur = nts[i + 1];
            let row = &back[i];
            let k = row
                .binary_search_by_key(&cur, |e| e.0)
                .map_err(|_| PrimError::Internal("broken back-pointer chain".into()))?;
            nts[i] = row[k].1;
        }
        Ok(Some(BestParse {
            logprob: end_best.0,
            nonterminals: nts,
        }))
    }

    /// ln of the best derivation's probability (-inf when not in the language): the max-product
    /// forward pass of [`RightLinear::best`] without back-pointers. O(n x arcs), memory O(N).
    pub fn best_logprob(&self, tokens: &[u32]) -> Result<f64> {
        self.check_tokens(tokens)?;
        let Some(last) = tokens.len().checked_sub(1) else {
            return Ok(f64::NEG_INFINITY);
        };
        let n = self.n_nonterminals;
        let mut score = vec![f64::NEG_INFINITY; n];
        let mut next = vec![f64::NEG_INFINITY; n];
        let mut live = vec![self.start as usize];
        let mut touched: Vec<usize> = Vec::new();
        score[self.start as usize] = 0.0;
        let mut end_best = f64::NEG_INFINITY;
        for (i, &tok) in tokens.iter().enumerate() {
            touched.clear();
            for &a in &live {
                for &(t, b, lp) in &self.arcs[a] {
                    if t != tok {
                        continue;
                    }
                    let v = score[a] + lp;
                    match b {
                        None if i == last => end_best = end_best.max(v),
                        None => {}
                        Some(b) => {
                            let b = b as usize;
                            if next[b] == f64::NEG_INFINITY {
                                touched.push(b);
                            }
                            next[b] = next[b].max(v);
                        }
                    }
                }
            }
            for &a in &live {
                score[a] = f64::NEG_INFINITY;
            }
            for &b in &touched {
                score[b] = next[b];
                next[b] = f64::NEG_INFINITY;
            }
            std::mem::swap(&mut live, &mut touched);
            if live.is_empty() && i < last {
                return Ok(f64::NEG_INFINITY);
            }
        }
        Ok(end_best)
    }

    /// Forward pass: ln of the probability mass of the live nonterminals after `tokens`, and
    /// the mass of the derivations that ended exactly at the last token.
    fn forward(&self, tokens: &[u32]) -> (Vec<(usize, f64)>, f64) {
        let n = self.n_nonterminals;
        let mut mass = vec![f64::NEG_INFINITY; n];
        let mut nxt = vec![f64::NEG_INFINITY; n];
        let mut live: Vec<usize> = vec![self.start as usize];
        mass[self.start as usize] = 0.0;
        let mut ended = f64::NEG_INFINITY;
        for &tok in tokens {
            let mut touched = Vec::new();
            ended = f64::NEG_INFINITY;
            for &a in &live {
                for &(t, b, lp) in &self.arcs[a] {
                    if t != tok {
                        continue;
                    }
                    let v = mass[a] + lp;
                    match b {
                        None => ended = logsumexp2(ended, v),
                        Some(b) => {
                            let b = b as usize;
                            if nxt[b] == f64::NEG_INFINITY {
                                touched.push(b);
                            }
                            nxt[b] = logsumexp2(nxt[b], v);
                        }
                    }
                }
            }
            // reuse the two buffers: clear only what was written (O(live), not O(N))
            for &a in &live {
                mass[a] = f64::NEG_INFINITY;
            }
            for &b in &touched {
                mass[b] = nxt[b];
                nxt[b] = f64::NEG_INFINITY;
            }
            live = touched;
        }
        (live.into_iter().map(|a| (a, mass[a])).collect(), ended)
    }

    /// ln of the total (inside) probability of `tokens` (-inf when not in the language).
    pub fn inside(&self, tokens: &[u32]) -> Result<f64> {
        self.check_tokens(tokens)?;
        if tokens.is_empty() {
            return Ok(f64::NEG_INFINITY);
        }
        Ok(self.forward(tokens).1)
    }

    /// Distribution of the next terminal after `prefix`, with `None` for the end of the
    /// string; empty when the prefix cannot be continued or ended.
    pub fn next_symbols(&self, prefix: &[u32]) -> Result<Vec<(Option<u32>, f64)>> {
        self.check_tokens(prefix)?;
        let (live, ended) = self.forward(prefix);
        let mut acc: Vec<f64> = vec![f64::NEG_INFINITY; self.n_terminals];
        for (a, m) in live {
            for &(t, b, lp) in &self.arcs[a] {
                let rest = b.map_or(0.0, |b| self.completion[b as usize]);
                acc[t as usize] = logsumexp2(acc[t as usize], m + lp + rest);
            }
        }
        let end = if prefix.is_empty() {
            f64::NEG_INFINITY
        } else {
            ended
        };
        let total = acc.iter().fold(end, |s, &v| logsumexp2(s, v));
        if total == f64::NEG_INFINITY {
            return Ok(Vec::new());
        }
        let mut out: Vec<(Option<u32>, f64)> = Vec::new();
        if end > f64::NEG_INFINITY {
            out.push((None, (end - total).exp()));
        }
        for (t, v) in acc.iter().enumerate() {
            if *v > f64::NEG_INFINITY {
                out.push((Some(t as u32), (v - total).exp()));
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grammar::Pcfg;

    type R<'a> = (&'a str, &'a [(&'a str, bool)], f64);

    fn g(rules: &[R<'_>]) -> Pcfg {
        let named: Vec<crate::grammar::NamedRule> = rules
            .iter()
            .map(|(l, r, p)| {
                (
                    l.to_string(),
                    r.iter().map(|(s, t)| (s.to_string(), *t)).collect(),
                    *p,
                )
            })
            .collect();
        Pcfg::from_named(&named, None).unwrap()
    }

    #[test]
    fn next_symbols_count_only_derivations_that_end() {
        // B never ends: after nothing, only 'a' can start a sentence
        let gr = g(&[
            ("S", &[("a", true), ("S", false)], 0.5),
            ("S", &[("a", true)], 0.25),
            ("S", &[("b", true), ("B", false)], 0.25),
            ("B", &[("b", true), ("B", false)], 1.0),
        ]);
        let a = RightLinear::new(&gr).unwrap();
        let next = a.next_symbols(&[]).unwrap();
        assert_eq!(next.len(), 1);
        assert_eq!(next[0].0, Some(0));
        assert!((next[0].1 - 1.0).abs() < 1e-12);
        // a grammar whose derivations never end has no next symbol at all
        let never = g(&[("S", &[("a", true), ("S", false)], 1.0)]);
        assert!(RightLinear::new(&never)
            .unwrap()
            .next_symbols(&[])
            .unwrap()
            .is_empty());
    }

    fn worked() -> Pcfg {
        g(&[
            ("S", &[("P1", true), ("A", false)], 0.5),
            ("S", &[("P1", true), ("D", false)], 0.5),
            ("A", &[("P2", true), ("B", false)], 0.5),
            ("A", &[("P2", true), ("C", false)], 0.5),
            ("B", &[("P5", true)], 1.0),
            ("C", &[("P3", true)], 1.0),
            ("D", &[("P4", true), ("E", false)], 1.0),
            ("E", &[("P5", true), ("F", false)], 1.0),
            ("F", &[("P6", true)], 1.0),
        ])
    }

    fn ids(gr: &Pcfg, toks: &[&str]) -> Vec<u32> {
        toks.iter().map(|t| gr.terminal(t).unwrap()).collect()
    }

    #[test]
    fn worked_example() {
        let gr = worked();
        let rl = RightLinear::new(&gr).unwrap();
        let p = rl.best(&ids(&gr, &["P1", "P2", "P5"])).unwrap().unwrap();
        assert!((p.logprob - 0.25f64.ln()).abs() < 1e-12);
        assert_eq!(p.nonterminals.len(), 3);
        assert!(rl
            .best(&ids(&gr, &["P1", "P2", "P5", "P6"]))
            .unwrap()
            .is_none());
        assert!(
            (rl.inside(&ids(&gr, &["P1", "P4", "P5", "P6"])).unwrap() - 0.5f64.ln()).abs() < 1e-12
        );
        let nx = rl.next_symbols(&ids(&gr, &["P1"])).unwrap();
        assert_eq!(nx.len(), 2);
        let end = rl.next_symbols(&ids(&gr, &["P1", "P2", "P5"])).unwrap();
        assert_eq!(end, vec![(None, 1.0)]);
    }

    #[test]
    fn inside_sums_ambiguous_derivations() {
        // S -> a A [0.5] | a B [0.5]; A -> b [1]; B -> b [1]: two derivations of "a b"
        let gr = g(&[
            ("S", &[("a", true), ("A", false)], 0.5),
            ("S", &[("a", true), ("B", false)], 0.5),
            ("A", &[("b", true)], 1.0),
            ("B", &[("b", true)], 1.0),
        ]);
        let rl = RightLinear::new(&gr).unwrap();
        let toks = ids(&gr, &["a", "b"]);
        assert!((rl.best(&toks).unwrap().unwrap().logprob - 0.5f64.ln()).abs() < 1e-12);
        assert!(rl.inside(&toks).unwrap().abs() < 1e-12);
    }

    #[test]
    fn long_streams_are_linear() {
        // S -> a S [0.5] | a [0.5]
        let gr = g(&[
            ("S", &[("a", true), ("S", false)], 0.5),
            ("S", &[("a", true)], 0.5),
        ]);
        let rl = RightLinear::new(&gr).unwrap();
        let toks = vec![0u32; 1_000_000];
        let p = rl.best(&toks).unwrap().unwrap();
        assert!((p.logprob - 1_000_000.0 * 0.5f64.ln()).abs() < 1e-3);
    }

    #[test]
    fn best_logprob_equals_the_best_parse() {
        let gr = g(&[
            ("S", &[("a", true), ("A", false)], 0.5),
            ("S", &[("a", true), ("B", false)], 0.5),
            ("A", &[("b", true)], 0.3),
            ("A", &[("b", true), ("S", false)], 0.7),
            ("B", &[("b", true)], 0.9),
            ("B", &[("c", true), ("S", false)], 0.1),
        ]);
        let rl = RightLinear::new(&gr).unwrap();
        let (a, b, c) = (0u32, 1u32, 2u32);
        for toks in [
            vec![a, b],
            vec![a, b, a, b],
            vec![a, c, a, b],
            vec![a, c],
            vec![b],
            vec![],
        ] {
            let want = rl
                .best(&toks)
                .unwrap()
                .map_or(f64::NEG_INFINITY, |p| p.logprob);
            assert_eq!(rl.best_logprob(&toks).unwrap(), want, "{toks:?}");
        }
    }

    #[test]
    fn not_right_linear_is_none_and_bad_tokens_are_errors() {
        let gr = g(&[
            ("S", &[("A", false), ("b", true)], 1.0),
            ("A", &[("a", true)], 1.0),
        ]);
        assert!(RightLinear::new(&gr).is_none());
        let rl = RightLinear::new(&worked()).unwrap();
        assert!(rl.best(&[99]).is_err());
    }
}
