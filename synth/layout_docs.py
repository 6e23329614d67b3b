"""The per-kind tables of ``docs/artifact-format.md``, rendered from ``runtime.layouts``.

Each table sits between ``<!-- layout: KIND -->`` and ``<!-- /layout -->``;
``python -m synth.layout_docs`` rewrites them in place, and ``tests/unit/test_layout.py``
checks that the file holds exactly the rendered tables.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from runtime.layouts import LAYOUTS

DOC = Path(__file__).resolve().parents[1] / "docs" / "artifact-format.md"
BLOCK = re.compile(r"<!-- layout: (\w+) -->\n.*?<!-- /layout -->", re.S)


def block(kind: str) -> str:
    """The marked table of ``kind``."""
    note = ("Generated from `runtime/layouts.py` (`python -m synth.layout_docs`). Shapes are "
            "symbolic; one name is one size throughout the artifact.")
    return f"<!-- layout: {kind} -->\n{note}\n\n{LAYOUTS[kind].table()}\n<!-- /layout -->"


def rendered(text: str) -> str:
    """``text`` with every marked table re-rendered from its kind's layout."""
    return BLOCK.sub(lambda match: block(match.group(1)), text)


def documented_kinds(text: str) -> list[str]:
    """The kinds whose tables ``text`` marks, in order."""
    return BLOCK.findall(text)


def main() -> int:
    DOC.write_text(rendered(DOC.read_text()))
    print(f"rewrote the layout tables of {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
