"""Markdown tables of every FMU's variables, generated from the block definitions (the single
source of defaults, units, ranges and descriptions): docs/variables.md and ``quadtrack
variables``. ``python -m quadtrack.orchestration.commands.docs`` rewrites docs/variables.md;
tests/cli/test_docs.py checks it is current."""

from __future__ import annotations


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


def variability_note(link_prefix: str = "docs/") -> str:
    return ("A *fixed* parameter can be set until the end of initialization, a *tunable* one "
            "also between communication steps, keeping the block's state "
            f"([fmus.md]({link_prefix}fmus.md)).")


def variables_markdown(link_prefix: str = "docs/") -> str:
    """Every registered block's table; links relative to ``link_prefix`` (the repository's
    root: ``docs/``; inside docs/: ``""``)."""
    return "\n\n".join([variability_note(link_prefix), *(block_markdown(b) for b in _blocks())])
