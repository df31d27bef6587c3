"""Stochastic context-free grammars over primitives (thesis Sec. 4.2.5, Eq. 4.3–4.7).

:func:`action_grammar` builds the grammar of the learned action classes. Its nonterminals
carry the primitive they emit and the set of classes still consistent with the prefix
(thesis Sec. 4.2.5), so a path that is valid in the HMM but was never observed (Fig. 4.5's
P1 P2 P5 P6) has no parse. The grammar is right-linear (``A -> 'p' B | 'p'``).

:class:`Grammar` reads and writes NLTK's PCFG text (fixed-point probabilities, normalised
per left-hand side), converts to and from ``nltk.PCFG``, and parses in Rust: right-linear
grammars, and regular grammars of other shapes such as the stream grammars people write in
NLTK (``S -> ACT S | ACT``; see :attr:`Grammar.is_regular`), as weighted automata in
O(n x arcs), other grammars by probabilistic CKY (NLTK is only needed for ``to_nltk``). All log-probabilities are natural logarithms.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Optional, Union

from . import _primcore
from .errors import InvalidInputError

Symbol = tuple[str, bool]  # (name, is_terminal)
Tree = tuple[str, tuple[Union["Tree", str], ...]]

END = "</s>"


@dataclass(frozen=True)
class Rule:
    """``lhs -> rhs [prob]``; ``rhs`` is a tuple of (symbol, is_terminal)."""

    lhs: str
    rhs: tuple[Symbol, ...]
    prob: float

    def rhs_text(self) -> str:
        return " ".join(_quote(s) if term else s for s, term in self.rhs)


def _quote(s: str) -> str:
    if "'" not in s:
        return f"'{s}'"
    if '"' not in s:
        return f'"{s}"'
    raise InvalidInputError(
        f"terminal {s!r} contains both quote characters, which NLTK's text cannot represent"
    )


def format_prob(p: float) -> str:
    """Fixed-point text (NLTK rejects exponents such as 1e-05)."""
    text = f"{p:.10f}".rstrip("0")
    return text + "0" if text.endswith(".") else text


@dataclass(frozen=True, repr=False)
class Parse:
    """A best parse: its natural-log probability and its tree ``(label, children)``.

    Trees of long streams are deep (a right-linear grammar nests one level per token), so
    every walk here uses an explicit stack, never recursion."""

    logprob: float
    tree: Tree

    def __repr__(self) -> str:
        return f"Parse(logprob={self.logprob:.6g}, leaves={len(self.leaves())})"

    def to_nltk(self) -> Any:
        """The tree as ``nltk.Tree`` (the shape ``nltk.ViterbiParser`` returns)."""
        import nltk

        # post-order with an explicit stack: build children before their parent
        done: dict[int, Any] = {}
        stack: list[tuple[Any, bool]] = [(self.tree, False)]
        while stack:
            node, ready = stack.pop()
            if isinstance(node, str):
                continue
            if ready:
                kids = [k if isinstance(k, str) else done.pop(id(k)) for k in node[1]]
                done[id(node)] = nltk.Tree(node[0], kids)
            else:
                stack.append((node, True))
                stack.extend((k, False) for k in node[1] if not isinstance(k, str))
        return done[id(self.tree)]

    def leaves(self) -> list[str]:
        out: list[str] = []
        stack: list[Any] = [self.tree]
        while stack:
            node = stack.pop()
            if isinstance(node, str):
                out.append(node)
            else:
                stack.extend(reversed(node[1]))
        return out


class Grammar:
    """A probabilistic context-free grammar (see the module documentation)."""

    def __init__(self, rules: Iterable[Rule], start: str = "S"):
        self.rules: list[Rule] = list(rules)
        self.start = start
        if not self.rules:
            raise InvalidInputError("a grammar needs at least one rule")
        self._by_lhs: dict[str, list[Rule]] = defaultdict(list)
        for r in self.rules:
            self._by_lhs[r.lhs].append(r)
        if start not in self._by_lhs:
            raise InvalidInputError(f"the start symbol {start!r} has no rule")
        for lhs, rs in self._by_lhs.items():
            total = sum(r.prob for r in rs)
            if abs(total - 1.0) > 0.01:
                raise InvalidInputError(f"the probabilities of the rules of {lhs} sum to {total:.6f}, not 1")
        self._right_linear = all(
            (len(r.rhs) == 1 and r.rhs[0][1]) or (len(r.rhs) == 2 and r.rhs[0][1] and not r.rhs[1][1])
            for r in self.rules
        )
        # the Rust weighted automaton, compiled on first use (False: the grammar has none)
        self._automaton: Any = None
        self._cky: Any = None  # the Rust CKY parser of general grammars, compiled on first use

    def _engine(self) -> Any:
        """The compiled weighted automaton (primcore::grammar), or None when the grammar is
        not regular by primcore::grammar::regular's criterion."""
        if self._automaton is None:
            compiled = _primcore.GrammarAutomaton.compile(
                [(r.lhs, [(sym, term) for sym, term in r.rhs], r.prob) for r in self.rules], self.start
            )
            self._automaton = False if compiled is None else compiled
        return self._automaton or None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_automaton"] = None
        state["_cky"] = None
        return state

    # ------------------------------------------------------------------ text and NLTK
    @property
    def nonterminals(self) -> list[str]:
        return list(self._by_lhs)

    @property
    def terminals(self) -> list[str]:
        seen: dict[str, None] = {}
        for r in self.rules:
            for s, term in r.rhs:
                if term:
                    seen.setdefault(s)
        return list(seen)

    @property
    def is_right_linear(self) -> bool:
        return self._right_linear

    @property
    def is_regular(self) -> bool:
        """Whether the grammar runs as a weighted automaton, in time linear in the input:
        right-linear grammars, and grammars of other shapes in which no nonterminal reaches
        itself except as the last symbol of a rule and no unary rules form a cycle (e.g.
        ``S -> ACT S | ACT``, ``ACT -> A0 | A1``, ``A0 -> 'p1' A0_1``). Other grammars
        (self-embedding, left recursion) are parsed by CKY, in cubic time."""
        return self._engine() is not None

    def to_string(self) -> str:
        """NLTK PCFG text: one line per left-hand side, the start symbol first."""
        order = [self.start] + [n for n in self._by_lhs if n != self.start]
        lines = []
        for lhs in order:
            alts = " | ".join(f"{r.rhs_text()} [{format_prob(r.prob)}]" for r in self._by_lhs[lhs])
            lines.append(f"{lhs} -> {alts}")
        return "\n".join(lines) + "\n"

    def __str__(self) -> str:
        return self.to_string()

    def __repr__(self) -> str:
        return f"Grammar({len(self._by_lhs)} nonterminals, {len(self.rules)} rules)"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Grammar) and self.to_string() == other.to_string()

    def __hash__(self) -> int:
        return hash(self.to_string())

    def to_nltk(self) -> Any:
        """``nltk.PCFG`` of the same rules (requires the ``grammar`` extra: nltk)."""
        import nltk

        return nltk.PCFG.fromstring(self.to_string())

    @classmethod
    def from_nltk(cls, pcfg: Any) -> Grammar:
        rules = []
        for prod in pcfg.productions():
            rhs = tuple((str(s), isinstance(s, str)) for s in prod.rhs())
            rules.append(Rule(str(prod.lhs()), rhs, float(prod.prob())))
        return cls(rules, start=str(pcfg.start()))

    @classmethod
    def from_string(cls, text: str) -> Grammar:
        """Reads NLTK PCFG text (in Rust: ``primcore::grammar::text``). Bad syntax or
        probabilities that do not sum to 1 per left-hand side raise
        :class:`InvalidInputError` naming the line."""
        if not isinstance(text, str):
            raise InvalidInputError("grammar text must be a str")
        rules, start = _primcore.parse_grammar_text(text)
        return cls([Rule(lhs, tuple(rhs), prob) for lhs, rhs, prob in rules], start=start)

    # ------------------------------------------------------------------ parsing
    def parse(self, tokens: Sequence[str]) -> Optional[Parse]:
        """The most probable parse of ``tokens`` or None when they are not in the language
        (unknown symbols included)."""
        tokens = _tokens(tokens)
        if not tokens:
            return None
        if self._right_linear:
            return self._parse_right_linear(tokens)
        if self._engine() is not None:
            return self._parse_regular(tokens)
        return self._parse_general(tokens)

    def logprob(self, tokens: Sequence[str]) -> float:
        """Natural log-probability of the best parse; ``-inf`` when there is none. For
        right-linear grammars this runs in O(n x rules) in Rust, for streams of any length."""
        engine = self._automaton
        if engine and type(tokens) is list and tokens:
            try:  # the fast path: a list of str goes to Rust as it is
                return float(engine.best_logprob(tokens))
            except TypeError:
                pass
        tokens = _tokens(tokens)
        engine = self._engine()
        if engine is not None:
            return engine.best_logprob(tokens) if tokens else -math.inf
        p = self.parse(tokens)
        return -math.inf if p is None else p.logprob

    def inside_logprob(self, tokens: Sequence[str]) -> float:
        """Natural log of the total probability of ``tokens`` over all derivations (``-inf``
        when not in the language). Right-linear grammars: forward algorithm, O(n x rules);
        others: sum-product CKY with the unary series summed, O(n^3)."""
        tokens = _tokens(tokens)
        engine = self._engine()
        if engine is not None:
            return engine.inside(tokens)
        return self._general().inside(tokens)

    def prefix_logprob(self, prefix: Sequence[str]) -> float:
        """Natural log of the probability that a sentence starts with ``prefix``
        (Jelinek-Lafferty prefix probabilities; 0 for the empty prefix of a consistent
        grammar)."""
        return self._general().prefix(_tokens(prefix))

    def accepts(self, tokens: Sequence[str]) -> bool:
        return self.logprob(tokens) > -math.inf

    def next_symbols(self, prefix: Sequence[str]) -> dict[str, float]:
        """Distribution of the next primitive after ``prefix`` (``"</s>"``: the sequence
        ends), from prefix probabilities: the weighted automaton for right-linear grammars,
        Jelinek-Lafferty over the binarised grammar otherwise. Empty when the prefix cannot
        occur."""
        tokens = _tokens(prefix)
        # the automaton's distribution assumes every derivation ends (a consistent grammar);
        # prefix probabilities are exact for any grammar, so only right-linear ones (the
        # learned grammars, whose derivations always end) take the automaton
        engine = self._engine() if self._right_linear else self._general()
        return dict(sorted(engine.next_symbols(tokens)))

    def stream(
        self, p_continue: float = 0.5, *, before: Optional[str] = None, after: Optional[str] = None
    ) -> Grammar:
        """The grammar of streams of actions: every way this grammar can end an action may
        instead go on with a new action (``S -> ACTION S | ACTION`` in right-linear form),
        with probability ``p_continue``. Long recordings then parse as sequences of actions.
        ``before`` and ``after`` wrap every action in terminals, e.g. ``"approach"`` and
        ``"retrieve"`` for the hand segments of :class:`ObjectContextLearner`."""
        if not self._right_linear:
            raise InvalidInputError("stream() needs a right-linear grammar")
        if not (0.0 < p_continue < 1.0):
            raise InvalidInputError(f"p_continue must lie in (0, 1), got {p_continue!r}")

        def fresh(base: str) -> str:
            name = base
            while name in self._by_lhs:
                name += "_"
            return name

        head = fresh("STREAM") if before is not None else self.start
        tail = fresh("AFTER") if after is not None else None
        probs: dict[tuple[str, tuple[Symbol, ...]], float] = {}

        def add(lhs: str, rhs: tuple[Symbol, ...], p: float) -> None:
            probs[(lhs, rhs)] = probs.get((lhs, rhs), 0.0) + p

        if before is not None:
            add(head, ((before, True), (self.start, False)), 1.0)
        for r in self.rules:
            if len(r.rhs) == 2:
                add(r.lhs, r.rhs, r.prob)
            elif tail is not None:
                add(r.lhs, (r.rhs[0], (tail, False)), r.prob)
            else:
                add(r.lhs, r.rhs, r.prob * (1 - p_continue))
                add(r.lhs, (r.rhs[0], (head, False)), r.prob * p_continue)
        if tail is not None and after is not None:
            add(tail, ((after, True),), 1 - p_continue)
            add(tail, ((after, True), (head, False)), p_continue)
        return Grammar([Rule(lhs, rhs, p) for (lhs, rhs), p in probs.items()], start=head)

    def _parse_right_linear(self, tokens: list[str]) -> Optional[Parse]:
        best = self._engine().best(tokens)
        if best is None:
            return None
        logprob, nts = best
        tree: Union[Tree, str] = (nts[-1], (tokens[-1],))
        for k in range(len(tokens) - 2, -1, -1):
            tree = (nts[k], (tokens[k], tree))
        return Parse(logprob, tree)  # type: ignore[arg-type]

    def _parse_regular(self, tokens: list[str]) -> Optional[Parse]:
        """The automaton's best path as the tree of its leftmost derivation (explicit
        stacks: a stream grammar nests one level per action)."""
        best = self._engine().derivation(tokens)
        if best is None:
            return None
        logprob, rule_ids = best
        root: list[Any] = [self.start, []]
        open_nodes = [root]  # nonterminals still to expand, the leftmost on top
        for k in rule_ids:
            rule = self.rules[k]
            node = open_nodes.pop()
            kids: list[Any] = [sym if term else [sym, []] for sym, term in rule.rhs]
            node[1] = kids
            open_nodes.extend(kid for kid in reversed(kids) if not isinstance(kid, str))
        done: dict[int, Tree] = {}
        stack: list[tuple[list[Any], bool]] = [(root, False)]
        while stack:
            node, ready = stack.pop()
            if ready:
                children = tuple(k if isinstance(k, str) else done.pop(id(k)) for k in node[1])
                done[id(node)] = (node[0], children)
            else:
                stack.append((node, True))
                stack.extend((k, False) for k in node[1] if not isinstance(k, str))
        return Parse(logprob, done[id(root)])

    def _general(self) -> Any:
        """The compiled general engine (CKY best parse, inside and prefix probabilities)."""
        if self._cky is None:
            self._cky = _primcore.PcfgParser.compile(
                [(r.lhs, [(sym, term) for sym, term in r.rhs], r.prob) for r in self.rules], self.start
            )
        return self._cky

    def _parse_general(self, tokens: list[str]) -> Optional[Parse]:
        """Probabilistic CKY in Rust (binarised grammar, unary closure)."""
        best = self._general().best(tokens)
        if best is None:
            return None
        return Parse(best[0], best[1])


def _tokens(tokens: Any) -> list[str]:
    if isinstance(tokens, str):
        return tokens.split()
    return [str(t) for t in tokens]


def _normalise(weights: list[float]) -> list[float]:
    """Per-left-hand-side probabilities, rounded to 8 decimals so that the printed values sum
    to exactly 1 (the largest absorbs the rounding)."""
    total = sum(weights)
    probs = [round(w / total, 8) for w in weights]
    big = max(range(len(probs)), key=lambda i: probs[i])
    probs[big] = round(1.0 - sum(p for i, p in enumerate(probs) if i != big), 8)
    return probs


def action_grammar(
    classes: Sequence[tuple[int, Sequence[tuple[tuple[str, ...], int]]]],
    primitive_order: Sequence[str],
    probabilities: str = "uniform",
) -> Grammar:
    """The grammar of the action classes (thesis Sec. 4.2.5).

    ``classes`` lists ``(class index, [(member path, training count), ...])``; each member
    path is accepted. The nonterminal that emits primitive ``p`` with class set ``L`` is named
    ``B{k}C{m}`` (Appendix A), ``k`` the position of ``p`` in ``primitive_order`` (1-based),
    ``m`` the number of the label set. ``probabilities="uniform"`` gives each expansion of a
    nonterminal the same probability (Eq. 4.6, 4.7); ``"counts"`` weights expansions by the
    training sequences that take them.
    """
    if probabilities not in ("uniform", "counts"):
        raise InvalidInputError(
            f"invalid parameter `probabilities`: {probabilities!r}; use 'uniform' or 'counts'"
        )
    # trie: prefix -> [class set, count through, count ending]
    node_classes: dict[tuple[str, ...], set[int]] = defaultdict(set)
    through: dict[tuple[str, ...], int] = defaultdict(int)
    ending: dict[tuple[str, ...], int] = defaultdict(int)
    for ci, members in classes:
        for path, n in members:
            if not path:
                continue
            for k in range(1, len(path) + 1):
                node_classes[path[:k]].add(ci)
                through[path[:k]] += max(n, 1)
            ending[path] += max(n, 1)
    if not node_classes:
        raise InvalidInputError("cannot build a grammar without any non-empty primitive path")
    children: dict[tuple[str, ...], list[tuple[str, ...]]] = defaultdict(list)
    for v in sorted(node_classes, key=lambda p: (len(p), p)):
        if len(v) > 1:
            children[v[:-1]].append(v)
    prim_no = {p: i + 1 for i, p in enumerate(primitive_order)}

    def signature(v: tuple[str, ...]) -> Any:
        return (v[-1], v in ending, tuple(signature(c) for c in children[v]))

    labelsets: dict[frozenset, int] = {}
    # distinct futures of the nodes that share (primitive, label set), in order of appearance
    groups: dict[tuple[str, frozenset], list] = defaultdict(list)
    for v in sorted(node_classes, key=lambda p: (len(p), p)):
        key = frozenset(node_classes[v])
        labelsets.setdefault(key, len(labelsets) + 1)
        sig = signature(v)
        if sig not in groups[(v[-1], key)]:
            groups[(v[-1], key)].append(sig)

    def name(v: tuple[str, ...]) -> str:
        key = frozenset(node_classes[v])
        base = f"B{prim_no.get(v[-1], 0)}C{labelsets[key]}"
        sigs = groups[(v[-1], key)]
        if len(sigs) > 1:  # same primitive and classes but different continuations
            base += f"D{sigs.index(signature(v)) + 1}"
        return base

    rules: list[Rule] = []
    # S plays the nonterminal of the first primitive of every path
    firsts = [v for v in sorted(node_classes, key=lambda p: (len(p), p)) if len(v) == 1]
    s_alts: list[tuple[tuple[Symbol, ...], float]] = []
    for v in firsts:
        for c in children[v]:
            s_alts.append((((v[0], True), (name(c), False)), through[c]))
        if v in ending:
            s_alts.append((((v[0], True),), ending[v]))
    emitted: dict[str, list[tuple[tuple[Symbol, ...], float]]] = {}
    order: list[str] = []
    for v in sorted(node_classes, key=lambda p: (len(p), p)):
        if len(v) == 1:
            continue
        nt = name(v)
        alts: list[tuple[tuple[Symbol, ...], float]] = [
            (((v[-1], True), (name(c), False)), float(through[c])) for c in children[v]
        ]
        if v in ending:
            alts.append((((v[-1], True),), float(ending[v])))
        if nt not in emitted:
            emitted[nt] = alts
            order.append(nt)
        else:  # same nonterminal reached by another prefix: add up the counts
            merged = dict(emitted[nt])
            for rhs, w in alts:
                merged[rhs] = merged.get(rhs, 0.0) + w
            emitted[nt] = list(merged.items())

    def add(lhs: str, alts: list[tuple[tuple[Symbol, ...], float]]) -> None:
        weights = [1.0 if probabilities == "uniform" else float(w) for _, w in alts]
        for (rhs, _), p in zip(alts, _normalise(weights)):
            rules.append(Rule(lhs, rhs, p))

    add("S", s_alts)
    for nt in order:
        add(nt, emitted[nt])
    return Grammar(rules, start="S")
