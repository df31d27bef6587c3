"""The action grammar (thesis Sec. 4.2.5) and its NLTK round trip."""

import math

import nltk
import numpy as np
import primitives as pm
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from primitives.grammar import action_grammar

PRIMS = ["P1", "P2", "P3", "P4", "P5", "P6"]
WORKED = [
    (0, [(("P1", "P2", "P5"), 1)]),
    (1, [(("P1", "P2", "P3"), 1)]),
    (2, [(("P1", "P4", "P5", "P6"), 1)]),
]


def nltk_logprob(g, tokens):
    parser = nltk.ViterbiParser(g.to_nltk())
    try:
        tree = next(iter(parser.parse(list(tokens))), None)
    except ValueError:  # a token the grammar does not cover
        return -math.inf, None
    return (math.log(tree.prob()), tree) if tree is not None else (-math.inf, None)


def shape(t):
    return t if isinstance(t, str) else (str(t.label()), tuple(shape(k) for k in t))


def test_worked_example_of_the_design():
    g = action_grammar(WORKED, PRIMS)
    rules = {(r.lhs, r.rhs_text()): r.prob for r in g.rules}
    s_rules = {rhs: p for (lhs, rhs), p in rules.items() if lhs == "S"}
    assert len(s_rules) == 2 and all(p == 0.5 for p in s_rules.values())
    assert len(g.nonterminals) == 7  # S and the six N(p, L)
    assert g.accepts(["P1", "P2", "P5"]) and g.accepts(["P1", "P2", "P3"])
    assert g.accepts(["P1", "P4", "P5", "P6"])
    assert not g.accepts(["P1", "P2", "P5", "P6"]), "Fig. 4.5: valid in the HMM, not observed"
    assert g.logprob(["P1", "P2", "P5"]) == pytest.approx(math.log(0.25))
    assert g.logprob(["P1", "P4", "P5", "P6"]) == pytest.approx(math.log(0.5))
    assert g.logprob(["P1", "P2", "P5", "P6"]) == -math.inf
    # nonterminal names are plain identifiers such as B5C3 (Appendix A)
    assert all(n == "S" or n[0] == "B" and "C" in n for n in g.nonterminals)


def test_text_is_nltk_input_and_round_trips():
    g = action_grammar(WORKED, PRIMS)
    text = g.to_string()
    assert "e-" not in text and "E-" not in text
    pcfg = nltk.PCFG.fromstring(text)
    assert str(pcfg.start()) == "S"
    assert pm.Grammar.from_string(text) == g
    assert pm.Grammar.from_nltk(pcfg) == g
    for tokens in (["P1", "P2", "P5"], ["P1", "P4", "P5", "P6"], ["P1", "P2", "P5", "P6"]):
        ours = g.parse(tokens)
        theirs, tree = nltk_logprob(g, tokens)
        if ours is None:
            assert theirs == -math.inf
        else:
            assert ours.logprob == pytest.approx(theirs)
            assert shape(ours.to_nltk()) == shape(tree)


def test_counts_probabilities_and_fixed_point():
    g = action_grammar(
        [(0, [(("a", "b"), 7)]), (1, [(("a", "c"), 1)]), (2, [(("a", "d"), 1)])],
        ["a", "b", "c", "d"],
        probabilities="counts",
    )
    text = g.to_string()
    assert "[0.77777778]" in text and "[0.11111111]" in text
    assert g.logprob(["a", "b"]) == pytest.approx(math.log(0.77777778))
    nltk.PCFG.fromstring(text)


def test_learned_grammar_round_trips_through_nltk(chess_model):
    g = chess_model.grammar_
    back = pm.Grammar.from_nltk(g.to_nltk())
    assert back == g
    for p in sorted(set(chess_model.paths_))[:10]:
        theirs, _ = nltk_logprob(g, p)
        assert g.logprob(p) == pytest.approx(theirs)


def test_next_symbols():
    g = action_grammar(WORKED, PRIMS)
    assert g.next_symbols([]) == {"P1": 1.0}
    nxt = g.next_symbols(["P1"])
    assert nxt == pytest.approx({"P2": 0.5, "P4": 0.5})
    assert g.next_symbols(["P1", "P2", "P5"]) == {"</s>": 1.0}
    assert g.next_symbols(["P9"]) == {}


@pytest.mark.parametrize(
    "text,needle",
    [
        ("S -> 'a' [0.5]\n", "sum to 0.5"),
        ("S -> 'a' [0.5] | 'b'\n", "line 1"),
        ("S 'a' [1.0]\n", "line 1"),
        ("S -> 'a' [1.0]\nA -> 'b' [2.0]\n", "line 2"),
        ("S -> 'a' [x]\n", "line 1"),
        ("", "no rules"),
    ],
)
def test_bad_grammar_text(text, needle):
    with pytest.raises(pm.InvalidInputError, match=needle):
        pm.Grammar.from_string(text)


def test_general_grammars_parse_through_nltk():
    g = pm.Grammar.from_string("S -> A B [1.0]\nA -> 'a' [0.6] | A A [0.4]\nB -> 'b' [1.0]\n")
    assert not g.is_right_linear
    p = g.parse(["a", "a", "b"])
    assert p is not None and p.leaves() == ["a", "a", "b"]
    assert p.logprob == pytest.approx(math.log(0.6 * 0.6 * 0.4))
    assert g.parse(["b"]) is None and g.parse(["zzz"]) is None


paths = st.lists(st.lists(st.sampled_from("abcd"), min_size=1, max_size=4).map(tuple), min_size=1, max_size=5)


@settings(max_examples=60, deadline=None)
@given(
    paths,
    st.lists(st.lists(st.sampled_from("abcde"), min_size=1, max_size=5), max_size=4),
    st.sampled_from(["uniform", "counts"]),
)
def test_parser_equals_nltk_on_random_grammars(class_paths, probes, probabilities):
    classes = [(i, [(p, i + 1)]) for i, p in enumerate(sorted(set(class_paths)))]
    g = action_grammar(classes, list("abcd"), probabilities)
    for tokens in [list(p) for _, [(p, _)] in classes] + probes:
        ours = g.parse(tokens)
        theirs, tree = nltk_logprob(g, tokens)
        if theirs == -math.inf:
            assert ours is None
        else:
            assert ours.logprob == pytest.approx(theirs, abs=1e-9)
            assert shape(ours.to_nltk()) == shape(tree)  # our grammars are unambiguous
    for _, [(p, _)] in classes:
        assert g.accepts(p)


def test_same_primitive_and_classes_with_different_futures_are_kept_apart():
    # one class with members a x y and b x z: the two x nodes have the same label set but
    # different continuations, and must not share a nonterminal
    g = action_grammar([(0, [(("a", "x", "y"), 1), (("b", "x", "z"), 1)])], list("abxyz"))
    assert g.accepts(["a", "x", "y"]) and g.accepts(["b", "x", "z"])
    assert not g.accepts(["a", "x", "z"]) and not g.accepts(["b", "x", "y"])


def test_quotes_in_terminals():
    g = pm.Grammar.from_string('S -> "it\'s" [1.0]\n')
    assert g.accepts(["it's"])
    assert pm.Grammar.from_string(g.to_string()) == g
    with pytest.raises(pm.InvalidInputError, match="quote"):
        pm.Grammar([pm.grammar.Rule("S", (("a'b\"c", True),), 1.0)]).to_string()


def test_stream_grammar_parses_sequences_of_actions():
    g = action_grammar(WORKED, PRIMS)
    s = g.stream(0.25)
    one, two = ["P1", "P2", "P5"], ["P1", "P4", "P5", "P6"]
    assert s.accepts(one) and s.accepts(one + two + one)
    assert not s.accepts(one + ["P2"]) and not s.accepts(["P1", "P2", "P5", "P6"])
    expect = g.logprob(one) + g.logprob(two) + g.logprob(one) + 2 * math.log(0.25) + math.log(0.75)
    assert s.logprob(one + two + one) == pytest.approx(expect)
    theirs, _ = nltk_logprob(s, one + two)
    assert s.logprob(one + two) == pytest.approx(theirs)
    nltk.PCFG.fromstring(s.to_string())


def test_stream_grammar_with_approach_and_retrieve():
    g = action_grammar(WORKED, PRIMS)
    s = g.stream(0.25, before="approach", after="retrieve")
    one, two = ["P1", "P2", "P5"], ["P1", "P4", "P5", "P6"]
    wrap = ["approach", *one, "retrieve", "approach", *two, "retrieve"]
    assert s.accepts(wrap) and not s.accepts(one) and not s.accepts(wrap[:-1])
    expect = g.logprob(one) + g.logprob(two) + math.log(0.25) + math.log(0.75)
    assert s.logprob(wrap) == pytest.approx(expect)
    theirs, _ = nltk_logprob(s, wrap)
    assert theirs == pytest.approx(s.logprob(wrap))
    assert s.next_symbols(["approach", *one]) == {"retrieve": 1.0}
    assert s.next_symbols(["approach", *one, "retrieve"]) == pytest.approx({"</s>": 0.75, "approach": 0.25})


def test_long_streams_parse_in_rust():
    g = action_grammar(WORKED, PRIMS).stream(0.5)
    tokens = ["P1", "P2", "P3"] * 30_000
    lp = g.logprob(tokens)
    assert lp == pytest.approx(30_000 * math.log(0.25 * 0.5) - math.log(0.5) + math.log(0.5))
    assert g.inside_logprob(tokens) == pytest.approx(lp)  # unambiguous: inside = best
    assert g.next_symbols(tokens[:3]) == pytest.approx({"</s>": 0.5, "P1": 0.5})


_NT = ["S", "A", "B"]
_T = ["a", "b", "c"]


@st.composite
def general_grammars(draw):
    """Random small PCFGs of any rule shape: binary, mixed terminals, unary (cycles too)."""
    lines = []
    for lhs in _NT:
        k = draw(st.integers(1, 3))
        alts = []
        for _ in range(k):
            n = draw(st.integers(1, 3))
            rhs = [draw(st.sampled_from(_NT + _T)) for _ in range(n)]
            if rhs == [lhs]:
                rhs = ["a"]
            alts.append(" ".join(f"'{x}'" if x in _T else x for x in rhs))
        alts = sorted(set(alts))
        ws = [draw(st.integers(1, 5)) for _ in alts]
        probs = [round(w / sum(ws), 6) for w in ws]
        probs[-1] = round(1 - sum(probs[:-1]), 6)
        lines.append(f"{lhs} -> " + " | ".join(f"{a} [{p}]" for a, p in zip(alts, probs)))
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None)
@given(
    general_grammars(),
    st.lists(st.lists(st.sampled_from(_T), min_size=1, max_size=5), min_size=1, max_size=4),
)
def test_cky_equals_nltk_on_random_general_grammars(text, probes):
    g = pm.Grammar.from_string(text)
    for tokens in probes:
        ours = g.parse(tokens)
        theirs, tree = nltk_logprob(g, tokens)
        if theirs == -math.inf:
            assert ours is None
        else:
            assert ours is not None
            assert ours.logprob == pytest.approx(theirs, abs=1e-9)
            assert ours.leaves() == tokens


def test_long_parses_do_not_recurse():
    g = pm.Grammar.from_string("S -> 'a' S [0.5] | 'a' [0.5]\n")
    p = g.parse(["a"] * 5000)
    assert p is not None and len(p.leaves()) == 5000
    assert "5000" in repr(p)
    assert p.logprob == pytest.approx(5000 * math.log(0.5))


def _unary_acyclic(g):
    edges = {}
    for r in g.rules:
        if len(r.rhs) == 1 and not r.rhs[0][1]:
            edges.setdefault(r.lhs, set()).add(r.rhs[0][0])
    seen, done = set(), set()

    def visit(a):  # tiny graphs: recursion is fine here
        if a in done:
            return True
        if a in seen:
            return False
        seen.add(a)
        ok = all(visit(b) for b in edges.get(a, ()))
        done.add(a)
        return ok

    return all(visit(a) for a in list(edges))


def _all_derivations(g, tokens):
    """Every derivation of ``tokens`` from the start symbol as (ln p, tree shape), by
    enumeration over the original (not binarised) rules: the reference for tiny grammars."""
    from functools import cache

    by_lhs = {}
    for r in g.rules:
        by_lhs.setdefault(r.lhs, []).append(r)

    def splits(i, j, k):
        if k == 1:
            yield [(i, j)]
            return
        for m in range(i + 1, j - k + 2):
            for rest in splits(m, j, k - 1):
                yield [(i, m)] + rest

    @cache
    def derive(sym, i, j):
        out = []
        for r in by_lhs.get(sym, []):
            if r.prob == 0 or len(r.rhs) > j - i:
                continue
            for parts in splits(i, j, len(r.rhs)):
                combos = [(math.log(r.prob), ())]
                for (name, term), (a, b) in zip(r.rhs, parts):
                    if term:
                        opts = [(0.0, name)] if b - a == 1 and tokens[a] == name else []
                    else:
                        opts = derive(name, a, b)
                    combos = [(lp + lq, kids + (t,)) for lp, kids in combos for lq, t in opts]
                    if not combos:
                        break
                out.extend((lp, (sym, kids)) for lp, kids in combos)
        return out

    return derive(g.start, 0, len(tokens))


@settings(max_examples=150, deadline=None)
@given(
    general_grammars(),
    st.lists(st.lists(st.sampled_from(_T), min_size=1, max_size=4), min_size=1, max_size=3),
)
def test_inside_equals_the_sum_over_all_derivations(text, probes):
    """Inside = brute-force sum on tiny grammars; where the best parse is unique,
    our tree and NLTK's are that tree."""
    from hypothesis import assume

    g = pm.Grammar.from_string(text)
    assume(_unary_acyclic(g))
    for tokens in probes:
        ders = _all_derivations(g, tuple(tokens))
        inside = g.inside_logprob(tokens)
        if not ders:
            assert inside == -math.inf and g.parse(tokens) is None
            continue
        m = max(lp for lp, _ in ders)
        want = m + math.log(sum(math.exp(lp - m) for lp, _ in ders))
        assert inside == pytest.approx(want, abs=1e-9)
        best = [t for lp, t in ders if lp > m - 1e-9]
        ours = g.parse(tokens)
        assert ours is not None and ours.logprob == pytest.approx(m, abs=1e-9)
        if len(best) == 1:
            _, tree = nltk_logprob(g, tokens)
            assert shape(ours.to_nltk()) == best[0] == shape(tree)


@settings(max_examples=100, deadline=None)
@given(general_grammars(), st.lists(st.sampled_from(_T), max_size=3))
def test_prefix_probabilities_add_up(text, prefix):
    """P(prefix) = P(prefix is the sentence) + sum_a P(prefix a), and next_symbols is that
    split normalised."""
    g = pm.Grammar.from_string(text)
    pre = g.prefix_logprob(prefix)
    nxt = g.next_symbols(prefix)
    if pre == -math.inf:
        assert nxt == {}
        return
    parts = {a: math.exp(g.prefix_logprob(prefix + [a]) - pre) for a in _T}
    parts["</s>"] = math.exp(g.inside_logprob(prefix) - pre) if prefix else 0.0
    total = sum(parts.values())
    # critical grammars (S -> S S [0.5] | 'a' [0.5]: one expected child) sum their prefix
    # series slowly, to about 1e-7
    assert total == pytest.approx(1.0, abs=1e-6)
    want = {a: p for a, p in parts.items() if p > 0}
    assert set(nxt) == set(want)
    for a, p in want.items():
        assert nxt[a] == pytest.approx(p, abs=1e-6)  # the same slow series as above


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.lists(st.sampled_from(PRIMS), min_size=1, max_size=4).map(tuple),
        min_size=1,
        max_size=6,
        unique=True,
    ),
    st.lists(st.sampled_from(PRIMS), max_size=4),
)
def test_general_engine_equals_the_automaton_on_right_linear_grammars(paths, probe):
    """Two independent implementations: the weighted automaton and Jelinek-Lafferty."""
    g = action_grammar([(i, [(p, 1)]) for i, p in enumerate(paths)], PRIMS, "uniform")
    assert g.is_right_linear
    general = g._general()
    assert general.inside(probe) == pytest.approx(g.inside_logprob(probe), abs=1e-9)
    auto = g.next_symbols(probe)
    gen = dict(general.next_symbols(probe))
    assert set(auto) == set(gen)
    for a in auto:
        assert gen[a] == pytest.approx(auto[a], abs=1e-9)


def test_general_grammar_prediction_and_limits():
    g = pm.Grammar.from_string("S -> 'a' S 'b' [0.4] | 'a' 'b' [0.6]\n")
    assert not g.is_right_linear
    assert g.next_symbols(["a"]) == pytest.approx({"a": 0.4, "b": 0.6})
    assert g.next_symbols(["a", "a", "b"]) == pytest.approx({"b": 1.0})
    assert g.next_symbols(["a", "b"]) == pytest.approx({"</s>": 1.0})
    assert g.next_symbols(["x"]) == {}
    assert g.prefix_logprob([]) == pytest.approx(0.0)
    assert g.inside_logprob(["a", "a", "b", "b"]) == pytest.approx(math.log(0.4 * 0.6))
    # hostile input: bounded work, a clear error
    with pytest.raises(pm.ResourceLimitError, match="too many") as err:
        g.parse(["a"] * 20000)
    assert isinstance(err.value, pm.InvalidInputError)  # the class raised before it existed
    # a unary cycle of probability one (NLTK accepts sums within 0.01): an error, not a hang
    cyc = pm.Grammar.from_string("S -> A [1.0]\nA -> S [1.0] | 'a' [0.005]\n")
    with pytest.raises(pm.InvalidInputError, match="converge"):
        cyc.inside_logprob(["a"])


def test_huge_rule_counts_compile_and_parse():
    n = 20000
    text = "S -> " + " | ".join(f"'t{i}' A{i % 50} [{1 / n:.10f}]" for i in range(n)) + "\n"
    text += "".join(f"A{k} -> 'x' [1.0]\n" for k in range(50))
    g = pm.Grammar.from_string(text)
    assert g.is_right_linear and len(g.rules) == n + 50
    assert g.logprob(["t7", "x"]) == pytest.approx(math.log(1 / n))
    assert g.next_symbols(["t7"]) == {"x": 1.0}
    assert len(g.next_symbols([])) == n
    # the same size as a general grammar (binary rules) goes through CKY and inside
    gen = pm.Grammar.from_string(
        "S -> "
        + " | ".join(f"A{i % 50} B [{1 / 2000:.10f}]" for i in range(2000))
        + "\n"
        + "".join(f"A{k} -> 'a' [0.5] | 'b' [0.5]\n" for k in range(50))
        + "B -> 'a' [1.0]\n"
    )
    assert not gen.is_right_linear
    assert gen.inside_logprob(["b", "a"]) == pytest.approx(math.log(0.5))
    assert gen.parse(["b", "a"]).logprob == pytest.approx(math.log(0.5 / 2000))
    assert gen.next_symbols(["b"]) == pytest.approx({"a": 1.0})


def test_strong_recursion_is_exact_not_refused():
    """Left and unary recursion close to 1 converge through the exact closure."""
    g = pm.Grammar.from_string("S -> S 'x' [0.9999] | 'x' [0.0001]\n")
    assert g.next_symbols(["x"]) == pytest.approx({"x": 0.9999, "</s>": 0.0001})
    assert g.prefix_logprob(["x", "x"]) == pytest.approx(math.log(0.9999), abs=1e-9)
    u = pm.Grammar.from_string("S -> A [1.0]\nA -> S [0.999] | 'a' [0.001]\n")
    assert u.inside_logprob(["a"]) == pytest.approx(0.0, abs=1e-9)
    # a critical grammar: Z = 1 is reached to about sqrt(machine epsilon), the limit of
    # evaluating F(z) - z = (1 - z)^2 / 2 in double precision
    crit = pm.Grammar.from_string("S -> S S [0.5] | 'a' [0.5]\n")
    assert crit.prefix_logprob([]) == pytest.approx(0.0, abs=1e-7)


def _nltk_style_stream_grammar(actions):
    """The stream grammar as people write it in NLTK text: regular, not right-linear."""
    lines = ["S -> ACT S [0.3] | ACT [0.7]"]
    lines.append("ACT -> " + " | ".join(f"A{i} [{p}]" for i, (_, p) in enumerate(actions)))
    for i, (prims, _) in enumerate(actions):
        names = [f"A{i}"] + [f"A{i}_{k}" for k in range(1, len(prims))]
        for k, prim in enumerate(prims):
            rhs = f"'{prim}'" + (f" {names[k + 1]}" if k + 1 < len(prims) else "")
            lines.append(f"{names[k]} -> {rhs} [1.0]")
    return pm.Grammar.from_string("\n".join(lines) + "\n")


ACTIONS = [(("p1", "p2"), 0.5), (("p1", "p3", "p4"), 0.25), (("p5",), 0.25)]


def test_nltk_style_stream_grammars_run_as_automata_and_equal_nltk():
    g = _nltk_style_stream_grammar(ACTIONS)
    assert g.is_regular and not g.is_right_linear
    rng = np.random.default_rng(0)
    for _ in range(20):
        acts = rng.integers(len(ACTIONS), size=rng.integers(1, 5))
        tokens = [p for a in acts for p in ACTIONS[a][0]]
        ours = g.parse(tokens)
        theirs, tree = nltk_logprob(g, tokens)
        assert ours is not None and ours.logprob == pytest.approx(theirs, abs=1e-9)
        assert shape(ours.to_nltk()) == shape(tree)
        assert ours.leaves() == tokens
        assert g.logprob(tokens) == pytest.approx(theirs, abs=1e-9)
    assert g.parse(["p1", "p4"]) is None and g.logprob(["p2"]) == -math.inf


def test_regular_grammars_total_probabilities_equal_the_general_parser():
    from primitives import _primcore

    # ambiguous on purpose: "a b" is one action or two (the sums differ from the best parse)
    g = pm.Grammar.from_string("S -> X S [0.4] | X [0.6]\nX -> 'a' [0.5] | 'a' 'b' [0.3] | 'b' [0.2]\n")
    assert g.is_regular and not g.is_right_linear
    cky = _primcore.PcfgParser.compile([(r.lhs, list(r.rhs), r.prob) for r in g.rules], g.start)
    for tokens in (["a"], ["a", "b"], ["a", "b", "a", "b", "b"], ["b", "a"]):
        assert g.inside_logprob(tokens) == pytest.approx(cky.inside(tokens), abs=1e-12)
        ambiguous = "a b" in " ".join(tokens)
        assert (g.inside_logprob(tokens) > g.logprob(tokens) + 1e-9) == ambiguous


def test_a_stream_of_a_hundred_thousand_primitives_parses_as_an_automaton():
    g = _nltk_style_stream_grammar(ACTIONS)
    one = ["p1", "p2", "p1", "p3", "p4", "p5"]  # three actions
    tokens = one * 16_667  # 100,002 primitives, 50,001 actions
    p = g.parse(tokens)  # the general parser refuses this length (cubic cost)
    per_round = 3 * math.log(0.3) + math.log(0.5 * 0.25 * 0.25)
    assert p is not None and p.logprob == pytest.approx(16_667 * per_round - math.log(0.3) + math.log(0.7))
    assert len(p.leaves()) == len(tokens)
