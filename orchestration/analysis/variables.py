"""Markdown tables of every FMU's variables, generated from the block definitions (the single
source of defaults, units, ranges and descriptions).
``python -m quadtrack.orchestration.analysis.variables`` rewrites the README section between
the VARIABLES markers; tests/test_docs.py checks it is current."""

from __future__ import annotations

import sys

from quadtrack.paths import ROOT

README = ROOT / "README.md"
BEGIN = "<!-- BEGIN VARIABLES (python -m quadtrack.orchestration.analysis.variables) -->"
END = "<!-- END VARIABLES -->"


def _blocks():
    from quadtrack.fmus.blocks import entries

    return [e.block for e in entries()]


def _cell(text) -> str:
    return str(text).replace("|", "\\|")


def block_markdown(block) -> str:
    lines = [f"#### `{block.name}`", "", block.description + ".", "",
             "| variable | causality | unit | default / start | range | description |",
             "|---|---|---|---|---|---|"]
    for p in block.parameters:
        default = int(p.default) if p.kind == "Integer" else f"{p.default:.10g}"
        variability = "tunable" if p.tunable else "fixed"
        lines.append(f"| `{p.name}` | {variability} parameter ({p.kind}) | {p.unit or '–'} | "
                     f"{default} | {_cell(p.bounds_text())} | {_cell(p.description)} |")
    for s, _ in block.calculated:
        lines.append(f"| `{s.name}` | calculated parameter | {s.unit or '–'} | – | – | "
                     f"{_cell(s.description)} |")
    for s in block.inputs:
        lines.append(f"| `{s.name}` | input | {s.unit or '–'} | {s.start:g} | – | "
                     f"{_cell(s.description)} |")
    for s in block.outputs:
        lines.append(f"| `{s.name}` | output | {s.unit or '–'} | – | – | {_cell(s.description)} |")
    return "\n".join(lines)


VARIABILITY_NOTE = ("A *fixed* parameter can be set until the end of initialization, a *tunable* "
                    "one also between communication steps, keeping the block's state "
                    "([docs/fmus.md](docs/fmus.md)).")


def variables_markdown() -> str:
    return "\n\n".join([VARIABILITY_NOTE, *(block_markdown(b) for b in _blocks())])


def readme_with_variables(text: str) -> str:
    """``text`` with the section between the markers replaced by the generated tables."""
    if BEGIN not in text or END not in text:
        raise ValueError("README.md has no VARIABLES markers")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n\n{variables_markdown()}\n\n{END}{tail}"


def main() -> int:
    README.write_text(readme_with_variables(README.read_text()))
    print(f"updated {README}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
