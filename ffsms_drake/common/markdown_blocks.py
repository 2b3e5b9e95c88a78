"""Generated blocks in Markdown files, between ``<!-- prefix:name:begin -->`` and ``<!-- prefix:name:end -->``.

The docs' generator scripts (``docs/make_*_tables.py``, ``benchmarks/instructions_compare.py``) write
their tables there from stored results, so no number in the docs is typed; ``--check`` reports a
block that no longer matches its results.
"""

from __future__ import annotations

import sys
from pathlib import Path


def rewrite_blocks(text: str, prefix: str, tables: dict, names=None, where: str = "the file") -> str:
    """``text`` with each block ``prefix:name`` (``names``, default every table) replaced by ``tables[name]``;
    SystemExit naming the block when ``text`` lacks it or ``tables`` has no such part."""
    for name in tables if names is None else names:
        begin, end = f"<!-- {prefix}:{name}:begin -->", f"<!-- {prefix}:{name}:end -->"
        if begin not in text or end not in text:
            raise SystemExit(f"{where} has no {begin} ... {end} block")
        if name not in tables:
            raise SystemExit(f"the results have no '{name}' part for {where}'s {prefix}:{name} block")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n{tables[name]}\n{end}{tail}"
    return text


def update_files(root: Path, files: dict, prefix: str, tables: dict, check: bool, tool: str) -> int:
    """Rewrite the blocks of ``files`` ({path relative to ``root``: block names, or None for every
    table}); with ``check`` write nothing and return 1 if any file is stale (naming them on stderr)."""
    stale = []
    for rel, names in files.items():
        path = Path(root) / rel
        text = path.read_text()
        new = rewrite_blocks(text, prefix, tables, names, rel)
        if new != text:
            stale.append(str(rel))
            if not check:
                path.write_text(new)
    if check and stale:
        print(f"{tool}: stale: {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


__all__ = ["rewrite_blocks", "update_files"]
