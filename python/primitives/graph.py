"""The primitive graph of thesis Sec. 4.2.5 (Fig. 4.4, 4.5).

Nodes are primitives labelled with the classes whose paths contain them; an edge
``(p_i, p_j)`` exists when some path has ``p_i`` directly followed by ``p_j`` and is
labelled with the classes of those paths (a subset of the intersection of the node labels).
"""

from __future__ import annotations

from collections.abc import Iterable


class PrimitiveGraph:
    """Directed graph over primitives with label sets on nodes and edges."""

    def __init__(self, class_paths: Iterable[tuple[str, tuple[str, ...]]], shared: Iterable[str] = ()):
        self.nodes: dict[str, set[str]] = {}
        self.edges: dict[tuple[str, str], set[str]] = {}
        self.starts: set[str] = set()
        self.ends: set[str] = set()
        self.shared = set(shared)
        for label, path in class_paths:
            if not path:
                continue
            self.starts.add(path[0])
            self.ends.add(path[-1])
            for p in path:
                self.nodes.setdefault(p, set()).add(label)
            for a, b in zip(path[:-1], path[1:]):
                self.edges.setdefault((a, b), set()).add(label)

    def successors(self, node: str) -> list[str]:
        return sorted((b for (a, b) in self.edges if a == node), key=_natural)

    def to_dot(self) -> str:
        """Graphviz text: shared primitives as boxes, unique ones as ellipses, label sets
        on nodes and edges."""
        lines = ["digraph primitives {", "  rankdir=LR;"]
        for n in sorted(self.nodes, key=_natural):
            shape = "box" if n in self.shared else "ellipse"
            labels = ",".join(sorted(self.nodes[n]))
            extra = ", peripheries=2" if n in self.ends else ""
            lines.append(f'  "{n}" [shape={shape}{extra}, label="{n}\\n{{{labels}}}"];')
        for a, b in sorted(self.edges, key=lambda e: (_natural(e[0]), _natural(e[1]))):
            labels = ",".join(sorted(self.edges[(a, b)]))
            lines.append(f'  "{a}" -> "{b}" [label="{{{labels}}}"];')
        lines.append("}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"PrimitiveGraph({len(self.nodes)} primitives, {len(self.edges)} edges)"


def _natural(name: str) -> tuple:
    digits = "".join(ch for ch in name if ch.isdigit())
    return (name.rstrip("0123456789"), int(digits) if digits else -1, name)
