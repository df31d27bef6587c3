//! Longest substring common to at least two owners, by a generalised suffix automaton
//! (thesis Sec. 4.2.4 asks for the linear-time alternative to the O(nm) DP of Alg. 4.2.1).
//!
//! Build: O(n log s) for total length n over an alphabet of s state ids (transitions are
//! sorted vectors searched by bisection: automaton states have few out-edges, and a vector
//! keeps them in one allocation); marking the owners of each automaton state: O(n)
//! amortised, because a suffix-link walk stops at a state already seen by the same owner or
//! known to have two.

/// Sorted (symbol, target) transitions of one automaton state.
#[derive(Clone, Default)]
struct Edges(Vec<(u32, usize)>);

impl Edges {
    fn get(&self, c: &u32) -> Option<&usize> {
        self.0
            .binary_search_by_key(c, |e| e.0)
            .ok()
            .map(|i| &self.0[i].1)
    }
    fn contains_key(&self, c: &u32) -> bool {
        self.get(c).is_some()
    }
    fn insert(&mut self, c: u32, to: usize) {
        match self.0.binary_search_by_key(&c, |e| e.0) {
            Ok(i) => self.0[i].1 = to,
            Err(i) => self.0.insert(i, (c, to)),
        }
    }
}

impl std::ops::Index<&u32> for Edges {
    type Output = usize;
    fn index(&self, c: &u32) -> &usize {
        match self.get(c) {
            Some(v) => v,
            None => &usize::MAX,
        }
    }
}

struct Node {
    len: usize,
    link: Option<usize>,
    next: Edges,
    /// One occurrence: (string index, end offset inclusive).
    end: (usize, usize),
    last_owner: usize,
    owners: u8,
}

struct Automaton {
    nodes: Vec<Node>,
}

impl Automaton {
    fn new() -> Self {
        Self {
            nodes: vec![Node {
                len: 0,
                link: None,
                next: Edges::default(),
                end: (0, 0),
                last_owner: usize::MAX,
                owners: 0,
            }],
        }
    }

    fn clone_of(&mut self, q: usize, len: usize) -> usize {
        let c = Node {
            len,
            link: self.nodes[q].link,
            next: self.nodes[q].next.clone(),
            end: self.nodes[q].end,
            last_owner: usize::MAX,
            owners: 0,
        };
        self.nodes.push(c);
        self.nodes.len() - 1
    }

    /// Generalised extension: safe when a string restarts from the root.
    fn extend(&mut self, last: usize, c: u32, end: (usize, usize)) -> usize {
        if let Some(&q) = self.nodes[last].next.get(&c) {
            if self.nodes[last].len + 1 == self.nodes[q].len {
                return q;
            }
            let cl = self.clone_of(q, self.nodes[last].len + 1);
            self.nodes[q].link = Some(cl);
            let mut p = Some(last);
            while let Some(pp) = p {
                if self.nodes[pp].next.get(&c) == Some(&q) {
                    self.nodes[pp].next.insert(c, cl);
                    p = self.nodes[pp].link;
                } else {
                    break;
                }
            }
            return cl;
        }
        let cur = self.nodes.len();
        self.nodes.push(Node {
            len: self.nodes[last].len + 1,
            link: None,
            next: Edges::default(),
            end,
            last_owner: usize::MAX,
            owners: 0,
        });
        let mut p = Some(last);
        while let Some(pp) = p {
            if self.nodes[pp].next.contains_key(&c) {
                break;
            }
            self.nodes[pp].next.insert(c, cur);
            p = self.nodes[pp].link;
        }
        match p {
            None => self.nodes[cur].link = Some(0),
            Some(pp) => {
                let q = self.nodes[pp].next[&c];
                if self.nodes[pp].len + 1 == self.nodes[q].len {
                    self.nodes[cur].link = Some(q);
                } else {
                    let cl = self.clone_of(q, self.nodes[pp].len + 1);
                    let mut p2 = Some(pp);
                    while let Some(x) = p2 {
                        if self.nodes[x].next.get(&c) == Some(&q) {
                            self.nodes[x].next.insert(c, cl);
                            p2 = self.nodes[x].link;
                        } else {
                            break;
                        }
                    }
                    self.nodes[q].link = Some(cl);
                    self.nodes[cur].link = Some(cl);
                }
            }
        }
        cur
    }
}

/// The longest substring that occurs in strings of at least two different owners
/// (`owners[i]` owns `strings[i]`; several strings may share an owner, as the pieces of one
/// path do). Among equally long candidates the lexicographically smallest is returned, so
/// the answer does not depend on the order of the strings. `None` when no symbol is shared.
pub fn longest_common(strings: &[&[u32]], owners: &[usize]) -> Option<Vec<u32>> {
    let mut sa = Automaton::new();
    for (k, s) in strings.iter().enumerate() {
        let mut last = 0;
        for (i, &c) in s.iter().enumerate() {
            last = sa.extend(last, c, (k, i));
        }
    }
    for (k, s) in strings.iter().enumerate() {
        let owner = owners.get(k).copied().unwrap_or(k);
        let mut state = 0;
        for &c in s.iter() {
            state = match sa.nodes[state].next.get(&c) {
                Some(&nx) => nx,
                None => break,
            };
            let mut v = Some(state);
            while let Some(x) = v {
                if x == 0 {
                    break;
                }
                let node = &mut sa.nodes[x];
                if node.last_owner == owner || node.owners >= 2 {
                    break;
                }
                node.last_owner = owner;
                node.owners += 1;
                v = node.link;
            }
        }
    }
    let best_len = sa
        .nodes
        .iter()
        .filter(|n| n.owners >= 2)
        .map(|n| n.len)
        .max()?;
    sa.nodes
        .iter()
        .filter(|n| n.owners >= 2 && n.len == best_len)
        .map(|n| {
            let (k, e) = n.end;
            strings[k][e + 1 - best_len..=e].to_vec()
        })
        .min()
}

/// Non-overlapping occurrences of `pat` in `s`, scanning left to right (start offsets).
pub fn occurrences(s: &[u32], pat: &[u32]) -> Vec<usize> {
    let mut out = Vec::new();
    if pat.is_empty() || pat.len() > s.len() {
        return out;
    }
    let mut i = 0;
    while i + pat.len() <= s.len() {
        if &s[i..i + pat.len()] == pat {
            out.push(i);
            i += pat.len();
        } else {
            i += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeSet;

    fn brute(strings: &[Vec<u32>], owners: &[usize]) -> Option<Vec<u32>> {
        let mut best: Option<Vec<u32>> = None;
        for s in strings {
            for i in 0..s.len() {
                for j in i + 1..=s.len() {
                    let sub = &s[i..j];
                    let who: BTreeSet<usize> = strings
                        .iter()
                        .zip(owners)
                        .filter(|(t, _)| t.windows(sub.len()).any(|w| w == sub))
                        .map(|(_, o)| *o)
                        .collect();
                    if who.len() >= 2 {
                        let better = match &best {
                            None => true,
                            Some(b) => {
                                sub.len() > b.len() || (sub.len() == b.len() && sub < &b[..])
                            }
                        };
                        if better {
                            best = Some(sub.to_vec());
                        }
                    }
                }
            }
        }
        best
    }

    #[test]
    fn two_curves_share_their_head() {
        let a = [1u32, 2, 3, 4, 5, 6, 7, 8];
        let b = [1u32, 2, 3, 4, 9, 10, 11];
        assert_eq!(longest_common(&[&a, &b], &[0, 1]), Some(vec![1, 2, 3, 4]));
    }

    #[test]
    fn same_owner_does_not_count() {
        let a = [1u32, 2, 3];
        let b = [1u32, 2, 3];
        assert_eq!(longest_common(&[&a, &b], &[0, 0]), None);
    }

    #[test]
    fn occurrences_do_not_overlap() {
        assert_eq!(occurrences(&[1, 1, 1, 1, 1], &[1, 1]), vec![0, 2]);
    }

    proptest! {
        #[test]
        fn equals_brute_force(
            strings in prop::collection::vec(prop::collection::vec(0u32..4, 0..9), 1..5),
            owner_seed in prop::collection::vec(0usize..3, 5),
        ) {
            let owners: Vec<usize> = (0..strings.len()).map(|i| owner_seed[i]).collect();
            let refs: Vec<&[u32]> = strings.iter().map(|s| s.as_slice()).collect();
            prop_assert_eq!(longest_common(&refs, &owners), brute(&strings, &owners));
        }
    }
}
