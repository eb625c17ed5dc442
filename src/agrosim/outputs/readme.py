"""The README's generated blocks, rendered from ``agrosim reproduce``'s ``summary.json``.

Each block sits between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` in README.md; the text
between is exactly what :func:`readme_blocks` renders from a summary, so that no figure of the
study is typed into the README (a test renders them from a fresh run and compares). After a
change that moves the figures, regenerate them::

    agrosim reproduce --out results
    python -m agrosim.outputs.readme results/summary.json README.md
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

from agrosim.outputs import findings
from agrosim.outputs.document import Report


def _table(header: list[str], rows: list[list[str]]) -> str:
    rep = Report("")
    rep.table(header, rows)
    return "\n".join(rep.markdown().splitlines()[2:]).strip()


def readme_blocks(summary: dict[str, Any]) -> dict[str, str]:
    """Every generated block of the README, by name, from a reproduction's summary."""
    from agrosim.outputs.drive_report import readme_block
    from agrosim.outputs.reproduction_report import headline_table, remedies_table
    from agrosim.outputs.shaping_report import shaping_table

    return {
        "headline": _table(*headline_table(summary["headline"])),
        "findings": findings.wrap(findings.readme_findings(summary)),
        "choices": "\n".join(
            findings.wrap(f"- {b}", "  ") for b in findings.choice_bullets(summary)
        ),
        "remedies": _table(*remedies_table(summary)),
        "remedies-text": findings.wrap(findings.remedies_sentence(summary)),
        "real-drive": readme_block(summary).strip(),
        "shaping": _table(*shaping_table(summary)),
        "audit": findings.wrap(findings.audit_sentence(summary)),
    }


def block_pattern(name: str) -> re.Pattern[str]:
    """The regular expression of block ``name`` (its text is group 1)."""
    return re.compile(
        rf"<!-- {re.escape(name)}:start -->\n(.*?)\n<!-- {re.escape(name)}:end -->", re.S
    )


def render_readme(text: str, summary: dict[str, Any]) -> str:
    """``text`` with every generated block replaced by its rendering from ``summary``.

    Raises:
        ValueError: a block is missing from ``text``.
    """
    for name, body in readme_blocks(summary).items():
        pattern = block_pattern(name)
        if not pattern.search(text):
            raise ValueError(f"README block {name!r} is missing (<!-- {name}:start --> … end)")
        block = f"<!-- {name}:start -->\n{body}\n<!-- {name}:end -->"
        text = pattern.sub(lambda _m, b=block: b, text)  # type: ignore[misc]
    return text


def main(argv: list[str] | None = None) -> int:
    """``python -m agrosim.outputs.readme SUMMARY.json README.md``: rewrite the blocks."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m agrosim.outputs.readme SUMMARY.json README.md", file=sys.stderr)
        return 2
    summary = json.loads(Path(args[0]).read_text())
    readme = Path(args[1])
    readme.write_text(render_readme(readme.read_text(), summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
