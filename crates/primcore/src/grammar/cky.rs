//! Viterbi parsing of general PCFGs (any rule shape NLTK accepts: terminals mixed with
//! nonterminals, unary rules, unary cycles) by probabilistic CKY over a binarised grammar
//! with a max-product unary closure.
//!
//! Binarisation adds helper nonterminals that are spliced out of the returned trees, so a
//! tree has the shape NLTK's `ViterbiParser` returns. Cost O(n^3 B + n^2 N^2) for n tokens,
//! B binary rules and N nonterminals; the unary closure is O(N^3) once. Grammars beyond
//! 4,096 nonterminals after binarisation are refused ([`super::binarise`]).
#![allow(clippy::needless_range_loop)] // dense index arithmetic reads clearer as loops

use super::binarise::{binarise, Binarised};
use super::Pcfg;
use crate::error::{PrimError, Result};

/// A parse tree: a nonterminal with children (trees or terminal indices).
#[derive(Debug, Clone, PartialEq)]
pub enum Tree {
    Node(u32, Vec<Tree>),
    Leaf(u32),
}

#[derive(Debug, Clone, Copy)]
enum Back {
    None,
    Lex,
    Bin(u32, u32, usize),
    Unary(u32),
}

/// A grammar compiled for CKY.
#[derive(Debug, Clone)]
pub struct Cky {
    n: usize,
    /// Names of the original nonterminals (helpers are `>= n_orig`).
    n_orig: usize,
    lexical: Vec<Vec<(u32, f64)>>,
    binary: Vec<(u32, u32, u32, f64)>,
    /// first unary step of that best chain
    via: Vec<u32>,
    /// for every b, the (a, ln p) with a finite closure a =>+ b (a != b): the only work of
    /// the unary step, so helpers and symbols without unary rules cost nothing
    up: Vec<Vec<(u32, f64)>>,
    start: u32,
}

impl Cky {
    pub fn new(g: &Pcfg) -> Result<Self> {
        let Binarised {
            n,
            n_orig,
            lexical,
            binary,
            unary,
            start,
        } = binarise(g)?;
        // max-product unary closure (Floyd–Warshall; cycles never improve since ln p <= 0):
        // closure[a * n + b] is the best ln p of a =>* b by unary rules (0 for a == b)
        let mut closure = vec![f64::NEG_INFINITY; n * n];
        let mut via = vec![u32::MAX; n * n];
        for a in 0..n {
            closure[a * n + a] = 0.0;
        }
        for &(a, b, lp) in &unary {
            let (a, b) = (a as usize, b as usize);
            if a != b && lp > closure[a * n + b] {
                closure[a * n + b] = lp;
                via[a * n + b] = b as u32;
            }
        }
        for k in 0..n {
            for a in 0..n {
                let ak = closure[a * n + k];
                if ak == f64::NEG_INFINITY || a == k {
                    continue;
                }
                for b in 0..n {
                    if b == a {
                        continue;
                    }
                    let v = ak + closure[k * n + b];
                    if v > closure[a * n + b] {
                        closure[a * n + b] = v;
                        via[a * n + b] = via[a * n + k];
                    }
                }
            }
        }
        let mut up: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
        for a in 0..n {
            for b in 0..n {
                let c = closure[a * n + b];
                if a != b && c > f64::NEG_INFINITY {
                    up[b].push((a as u32, c));
                }
            }
        }
        Ok(Self {
            n,
            n_orig,
            lexical,
            binary,
            via,
            up,
            start,
        })
    }

    fn close(&self, cell: &mut [(f64, Back)]) {
        let before: Vec<(usize, f64)> = (0..self.n)
            .filter(|&b| cell[b].0 > f64::NEG_INFINITY && !self.up[b].is_empty())
            .map(|b| (b, cell[b].0))
            .collect();
        for (b, sb) in before {
            for &(a, c) in &self.up[b] {
                let v = sb + c;
                if v > cell[a as usize].0 {
                    cell[a as usize] = (v, Back::Unary(b as u32));
                }
            }
        }
    }

    /// Best parse of `tokens` (terminal ids): (ln p, tree), or None.
    pub fn best(&self, tokens: &[u32]) -> Result<Option<(f64, Tree)>> {
        self.best_with(tokens, &crate::interrupt::Never)
    }

    /// [`Cky::best`], asking `stop` once per span length whether to give up. Strings whose
    /// cubic cost would exceed about 2 x 10^10 rule applications are refused up front.
    pub fn best_with(
        &self,
        tokens: &[u32],
        stop: &dyn crate::interrupt::Interrupt,
    ) -> Result<Option<(f64, Tree)>> {
        let t = tokens.len();
        if t == 0 {
            return Ok(None);
        }
        if let Some(bad) = tokens.iter().find(|&&x| x as usize >= self.lexical.len()) {
            return Err(PrimError::InvalidInput(format!(
                "token id {bad} is not a terminal of the grammar"
            )));
        }
        let tf = t as f64;
        if tf * tf * tf * self.binary.len().max(1) as f64 / 6.0 > 2e10 {
            return Err(PrimError::ResourceLimit(format!(
                "{t} tokens are too many for a general grammar with {} binary rules (cubic \
                 cost); right-linear grammars parse streams of any length",
                self.binary.len()
            )));
        }
        let n = self.n;
        let idx = |i: usize, j: usize| i * (t + 1) + j;
        let mut chart: Vec<Vec<(f64, Back)>> = vec![Vec::new(); (t + 1) * (t + 1)];
        for (i, &tok) in tokens.iter().enumerate() {
            let mut cell = vec![(f64::NEG_INFINITY, Back::None); n];
            for &(a, lp) in &self.lexical[tok as usize] {
                if lp > cell[a as usize].0 {
                    cell[a as usize] = (lp, Back::Lex);
                }
            }
            self.close(&mut cell);
            chart[idx(i, i + 1)] = cell;
        }
        for w in 2..=t {
            crate::interrupt::check(stop)?;
            for i in 0..=t - w {
                let j = i + w;
                let mut cell = vec![(f64::NEG_INFINITY, Back::None); n];
                for k in i + 1..j {
                    let (left, right) = (&chart[idx(i, k)], &chart[idx(k, j)]);
                    for &(a, b, c, lp) in &self.binary {
                        let (lb, rc) = (left[b as usize].0, right[c as usize].0);
                        if lb == f64::NEG_INFINITY || rc == f64::NEG_INFINITY {
                            continue;
                        }
                        let v = lb + rc + lp;
                        if v > cell[a as usize].0 {
                            cell[a as usize] = (v, Back::Bin(b, c, k));
                        }
                    }
                }
                self.close(&mut cell);
                chart[idx(i, j)] = cell;
            }
        }
        let (lp, _) = chart[idx(0, t)][self.start as usize];
        if lp == f64::NEG_INFINITY {
            return Ok(None);
        }
        let tree = self.build(&chart, tokens, t, self.start, 0, t, 0)?;
        Ok(Some((lp, tree)))
    }

    /// Rebuilds the tree of `a` over `i..j`, expanding unary chains and splicing helpers.
    #[allow(clippy::too_many_arguments)]
    fn build(
        &self,
        chart: &[Vec<(f64, Back)>],
        tokens: &[u32],
        t: usize,
        a: u32,
        i: usize,
        j: usize,
        depth: usize,
    ) -> Result<Tree> {
        if depth > 4 * t + 4 * self.n + 16 {
            return Err(PrimError::Internal(
                "parse tree reconstruction did not terminate".into(),
            ));
        }
        let n = self.n;
        let cell = &chart[i * (t + 1) + j];
        let kids = match cell[a as usize].1 {
            Back::Lex => vec![Tree::Leaf(tokens[i])],
            Back::Bin(b, c, k) => {
                let mut out = Vec::new();
                for (x, lo, hi) in [(b, i, k), (c, k, j)] {
                    match self.build(chart, tokens, t, x, lo, hi, depth + 1)? {
                        // helpers (binarisation, pre-terminals) give their children to the parent
                        Tree::Node(h, ch) if h as usize >= self.n_orig => out.extend(ch),
                        other => out.push(other),
                    }
                }
                out
            }
            Back::Unary(b) => {
                // the best chain a -> s1 -> ... -> b: expand one step at a time
                let step = self.via[a as usize * n + b as usize];
                if step == u32::MAX {
                    return Err(PrimError::Internal("broken unary chain".into()));
                }
                let sub = if step == b {
                    self.build_no_unary(chart, tokens, t, b, i, j, depth + 1)?
                } else {
                    self.build_chain(chart, tokens, t, step, b, i, j, 0)?
                };
                vec![sub]
            }
            Back::None => return Err(PrimError::Internal("missing back-pointer".into())),
        };
        Ok(Tree::Node(a, kids))
    }

    /// The tree of `from` deriving `to` by the unary chain, then `to`'s own expansion.
    #[allow(clippy::too_many_arguments)]
    fn build_chain(
        &self,
        chart: &[Vec<(f64, Back)>],
        tokens: &[u32],
        t: usize,
        from: u32,
        to: u32,
        i: usize,
        j: usize,
        depth: usize,
    ) -> Result<Tree> {
        if from == to {
            return self.build_no_unary(chart, tokens, t, to, i, j, depth);
        }
        let step = self.via[from as usize * self.n + to as usize];
        // a best unary chain is a simple path: at most n steps
        if step == u32::MAX || depth > self.n {
            return Err(PrimError::Internal("broken unary chain".into()));
        }
        Ok(Tree::Node(
            from,
            vec![self.build_chain(chart, tokens, t, step, to, i, j, depth + 1)?],
        ))
    }

    /// `b`'s expansion over `i..j` without its own unary step (the chain already reached it):
    /// its best lexical or binary analysis.
    #[allow(clippy::too_many_arguments)]
    fn build_no_unary(
        &self,
        chart: &[Vec<(f64, Back)>],
        tokens: &[u32],
        t: usize,
        b: u32,
        i: usize,
        j: usize,
        depth: usize,
    ) -> Result<Tree> {
        let cell = &chart[i * (t + 1) + j];
        match cell[b as usize].1 {
            Back::Unary(_) => {
                // b's best score came through another unary chain; recompute its best
                // non-unary analysis
                let (mut best, mut back) = (f64::NEG_INFINITY, Back::None);
                if j == i + 1 {
                    for &(a, lp) in &self.lexical[tokens[i] as usize] {
                        if a == b && lp > best {
                            best = lp;
                            back = Back::Lex;
                        }
                    }
                }
                for k in i + 1..j {
                    for &(a, x, y, lp) in &self.binary {
                        if a != b {
                            continue;
                        }
                        let v = chart[i * (t + 1) + k][x as usize].0
                            + chart[k * (t + 1) + j][y as usize].0
                            + lp;
                        if v > best {
                            best = v;
                            back = Back::Bin(x, y, k);
                        }
                    }
                }
                let mut patched = chart.to_vec();
                patched[i * (t + 1) + j][b as usize] = (best, back);
                self.build(&patched, tokens, t, b, i, j, depth + 1)
            }
            _ => self.build(chart, tokens, t, b, i, j, depth + 1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grammar::NamedRule;

    fn pcfg(rules: &[(&str, &[&str], f64)]) -> Pcfg {
        // lower-case symbols are terminals
        let named: Vec<NamedRule> = rules
            .iter()
            .map(|(l, r, p)| {
                let rhs = r
                    .iter()
                    .map(|s| (s.to_string(), s.chars().all(|c| c.is_lowercase())))
                    .collect();
                (l.to_string(), rhs, *p)
            })
            .collect();
        Pcfg::from_named(&named, None).unwrap()
    }

    fn show(g: &Pcfg, t: &Tree) -> String {
        match t {
            Tree::Leaf(a) => g.terminals[*a as usize].clone(),
            Tree::Node(n, k) => format!(
                "({} {})",
                g.nonterminals[*n as usize],
                k.iter().map(|x| show(g, x)).collect::<Vec<_>>().join(" ")
            ),
        }
    }

    #[test]
    fn mixed_terminals_and_long_rules_give_nltk_shaped_trees() {
        let g = pcfg(&[("S", &["a", "X", "b", "X"], 1.0), ("X", &["c"], 1.0)]);
        let cky = Cky::new(&g).unwrap();
        let toks: Vec<u32> = ["a", "c", "b", "c"]
            .iter()
            .map(|t| g.terminal(t).unwrap())
            .collect();
        let (lp, tree) = cky.best(&toks).unwrap().unwrap();
        assert!(lp.abs() < 1e-12);
        assert_eq!(show(&g, &tree), "(S a (X c) b (X c))");
    }

    #[test]
    fn unary_chains_and_cycles() {
        // S -> A [1]; A -> B [0.5] | 'x' [0.5]; B -> A [0.5] | 'x' [0.5]: a unary cycle
        let g = pcfg(&[
            ("S", &["A"], 1.0),
            ("A", &["B"], 0.5),
            ("A", &["x"], 0.5),
            ("B", &["A"], 0.5),
            ("B", &["x"], 0.5),
        ]);
        let cky = Cky::new(&g).unwrap();
        let (lp, tree) = cky.best(&[0]).unwrap().unwrap();
        assert!((lp - 0.5f64.ln()).abs() < 1e-12);
        assert_eq!(show(&g, &tree), "(S (A x))");
        assert!(cky.best(&[0, 0]).unwrap().is_none());
    }

    #[test]
    fn deep_trees_with_unary_chains() {
        // A0 -> A1 -> A2 -> A3, A3 -> A0 'x' | 'x': every level repeats the chain
        let g = pcfg(&[
            ("A0", &["A1"], 1.0),
            ("A1", &["A2"], 1.0),
            ("A2", &["A3"], 1.0),
            ("A3", &["A0", "x"], 0.5),
            ("A3", &["x"], 0.5),
        ]);
        let cky = Cky::new(&g).unwrap();
        let (lp, _) = cky.best(&[0; 60]).unwrap().unwrap();
        assert!((lp - 60.0 * 0.5f64.ln()).abs() < 1e-9);
    }

    #[test]
    fn empty_rules_and_bad_tokens_are_errors() {
        let named: Vec<NamedRule> = vec![("S".into(), vec![], 1.0)];
        let g = Pcfg::from_named(&named, None).unwrap();
        assert!(Cky::new(&g).is_err());
        let g = pcfg(&[("S", &["a"], 1.0)]);
        assert!(Cky::new(&g).unwrap().best(&[7]).is_err());
    }
}
