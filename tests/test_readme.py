"""The README's examples run as written, and print what their comments say where a comment
gives the value (``print(...)  # 1.0``)."""

import ast
import pathlib
import re

import pytest

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def _stated_values(block: str) -> list[str]:
    """The printed values a block's comments state exactly (a number after ``#``)."""
    out = []
    for line in block.splitlines():
        m = re.match(r"\s*print\(.*\)\s*#\s*(.+?)\s*$", line)
        if not m:
            continue
        try:
            value = ast.literal_eval(m.group(1))
        except (ValueError, SyntaxError):
            continue  # a description, not a value
        if isinstance(value, (int, float)):  # "'ml-pd', ..." is an example, not a value
            out.append(str(value))
    return out


def test_the_readme_states_some_values():
    assert any(_stated_values(b) for b in BLOCKS), "no example states what it prints"


@pytest.mark.parametrize("block", BLOCKS)
def test_readme_example_runs(block, capsys):
    exec(compile(block, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed, "the example printed nothing"
    for value in _stated_values(block):
        assert value in printed, f"the README says {value} is printed; it printed {printed}"
