//! NLTK's PCFG text (`nltk.PCFG.fromstring`) read into named rules, with errors that name the
//! line. One rule line is `LHS -> rhs [p] | rhs [p] ...`; a right-hand side is a sequence of
//! quoted terminals (`'a'` or `"a"`, backslash escapes) and nonterminal names
//! (`[A-Za-z_][A-Za-z0-9_-]*`). Blank lines and lines starting with `#` are skipped. The
//! first left-hand side is the start symbol. Probabilities must lie in [0, 1] and sum to 1
//! within 0.01 (NLTK's tolerance) per left-hand side. Work is linear in the text; nothing
//! recurses, so hostile input (huge lines, many rules) costs time proportional to its size.

use super::NamedRule;
use crate::error::{PrimError, Result};
use std::collections::BTreeMap;

fn err(line: usize, msg: impl std::fmt::Display) -> PrimError {
    PrimError::InvalidInput(format!("grammar line {line}: {msg}"))
}

fn is_ident_start(c: char) -> bool {
    c.is_ascii_alphabetic() || c == '_'
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_' || c == '-'
}

/// The rules of `text` and its start symbol.
pub fn parse(text: &str) -> Result<(Vec<NamedRule>, String)> {
    let mut rules: Vec<NamedRule> = Vec::new();
    let mut start: Option<String> = None;
    let mut first_line: BTreeMap<String, usize> = BTreeMap::new();
    for (k, raw) in text.lines().enumerate() {
        let no = k + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some((lhs, body)) = line.split_once("->") else {
            return Err(err(no, format!("expected 'LHS -> RHS [p]', got {raw:?}")));
        };
        let lhs = lhs.trim();
        let mut chars = lhs.chars();
        if !(chars.next().is_some_and(is_ident_start) && chars.all(is_ident)) {
            return Err(err(no, format!("{lhs:?} is not a nonterminal name")));
        }
        start.get_or_insert_with(|| lhs.to_string());
        first_line.entry(lhs.to_string()).or_insert(no);
        for (rhs, p) in alternatives(body, no)? {
            rules.push((lhs.to_string(), rhs, p));
        }
    }
    let Some(start) = start else {
        return Err(PrimError::InvalidInput("grammar text has no rules".into()));
    };
    let mut sums: BTreeMap<&str, f64> = BTreeMap::new();
    for (lhs, _, p) in &rules {
        *sums.entry(lhs.as_str()).or_insert(0.0) += p;
    }
    for (lhs, total) in sums {
        if (total - 1.0).abs() > 0.01 {
            let no = first_line.get(lhs).copied().unwrap_or(0);
            return Err(err(
                no,
                format!("the probabilities of {lhs} sum to {total:.6}, not 1"),
            ));
        }
    }
    Ok((rules, start))
}

type Alternative = (Vec<(String, bool)>, f64);

fn alternatives(body: &str, no: usize) -> Result<Vec<Alternative>> {
    let mut out = Vec::new();
    let mut rhs: Vec<(String, bool)> = Vec::new();
    let mut prob: Option<f64> = None;
    let chars: Vec<char> = body.trim_end().chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c == '|' {
            let Some(p) = prob.take() else {
                return Err(err(no, "an alternative has no [probability]"));
            };
            out.push((std::mem::take(&mut rhs), p));
            i += 1;
            continue;
        }
        if prob.is_some() && c != '[' {
            return Err(err(no, "symbols after the [probability] of an alternative"));
        }
        match c {
            '[' => {
                let Some(end) = chars[i + 1..].iter().position(|&x| x == ']') else {
                    return Err(err(no, "an unclosed [probability]"));
                };
                let text: String = chars[i + 1..i + 1 + end].iter().collect();
                if prob.is_some() {
                    return Err(err(no, "two [probabilities] for one alternative"));
                }
                let p: f64 = text
                    .trim()
                    .parse()
                    .map_err(|_| err(no, format!("[{text}] is not a probability")))?;
                if !(0.0..=1.0).contains(&p) {
                    return Err(err(no, format!("probability {p} is outside [0, 1]")));
                }
                prob = Some(p);
                i += end + 2;
            }
            '\'' | '"' => {
                let mut name = String::new();
                let mut j = i + 1;
                let mut closed = false;
                while j < chars.len() {
                    match chars[j] {
                        '\\' if j + 1 < chars.len() => {
                            name.push(chars[j + 1]);
                            j += 2;
                        }
                        q if q == c => {
                            closed = true;
                            j += 1;
                            break;
                        }
                        other => {
                            name.push(other);
                            j += 1;
                        }
                    }
                }
                if !closed {
                    return Err(err(no, "an unclosed quoted terminal"));
                }
                rhs.push((name, true));
                i = j;
            }
            c if is_ident_start(c) => {
                let mut j = i;
                while j < chars.len() && is_ident(chars[j]) {
                    j += 1;
                }
                rhs.push((chars[i..j].iter().collect(), false));
                i = j;
            }
            _ => {
                let rest: String = chars[i..].iter().collect();
                return Err(err(no, format!("cannot read {:?}", rest.trim())));
            }
        }
    }
    let Some(p) = prob else {
        return Err(err(no, "the last alternative has no [probability]"));
    };
    out.push((rhs, p));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn reads_nltk_text() {
        let (rules, start) = parse(
            "# a comment\nS -> NP VP [1.0]\nNP -> 'the' N [0.5] | \"it's\" [0.5]\n\
             N -> 'a\\'b' [1]\nVP -> 'runs' [1.0]\n",
        )
        .unwrap();
        assert_eq!(start, "S");
        assert_eq!(rules.len(), 5);
        assert_eq!(rules[2].1, vec![("it's".to_string(), true)]);
        assert_eq!(rules[3].1, vec![("a'b".to_string(), true)]);
    }

    #[test]
    fn errors_name_the_line() {
        for (text, needle) in [
            ("S -> 'a' [0.5]\n", "sum to 0.5"),
            ("S -> 'a' [0.5] | 'b'\n", "line 1"),
            ("S 'a' [1.0]\n", "line 1"),
            ("S -> 'a' [1.0]\nA -> 'b' [2.0]\n", "line 2"),
            ("S -> 'a' [x]\n", "line 1"),
            ("S -> 'a [1.0]\n", "unclosed"),
            ("S -> 'a' [1.0\n", "unclosed"),
            ("S -> 'a' [1.0] 'b'\n", "after the"),
            ("", "no rules"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text:?}: {e}");
        }
    }

    proptest! {
        /// Any text: rules or an error, never a panic.
        #[test]
        fn never_panics(text in ".{0,200}") {
            let _ = parse(&text);
        }

        #[test]
        fn never_panics_on_grammar_like_text(parts in prop::collection::vec(
            prop::sample::select(vec!["S", "A", " -> ", "'a'", "\"b\"", " | ", "[0.5]", "[1.0]", "[", "]", "\n", "\\", "'", "#", "->"]),
            0..40,
        )) {
            let _ = parse(&parts.concat());
        }
    }
}
