"""Every ```python block of README.md runs, in order, as a user would paste it.

The blocks share one namespace (a later block may use what an earlier one defined) and run in a
scratch folder; a block that defines ``test_*`` functions has them called, so a test shown in
the README is a test that passes. Shell blocks are not run.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from mpmath import iv, mp

README = Path(__file__).resolve().parents[1] / "README.md"
_BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def python_blocks() -> list[tuple[int, str]]:
    """``(line number, code)`` of each python block of the README."""
    text = README.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 2, m.group(1)) for m in _BLOCK.finditer(text)]


def test_the_readme_has_python_blocks():
    assert len(python_blocks()) >= 3


def test_every_readme_python_block_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "readme"}
    precision = iv.prec, mp.prec
    try:
        for line, code in python_blocks():
            before = set(namespace)
            exec(compile(code, f"README.md:{line}", "exec"), namespace)  # noqa: S102
            tests = [n for n in namespace if n.startswith("test_") and n not in before]
            for name in tests:
                try:
                    namespace[name]()
                except Exception as exc:  # pragma: no cover - the message is the point
                    pytest.fail(f"README.md:{line}: {name} failed: {exc!r}")
    finally:
        iv.prec, mp.prec = precision
