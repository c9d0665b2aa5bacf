"""The generated parts of the user documentation, written from the code so that they cannot
drift: the lists of README.md (blocks, shipped systems, parameter sets, campaign specs), the
variable tables of docs/variables.md, the call-sequence table of docs/fmus.md (from
fmus/states.py) and the option tables of docs/cli.md.

Each part sits between ``<!-- BEGIN NAME (...) -->`` and ``<!-- END NAME -->`` markers;
``python -m quadtrack.orchestration.commands.docs`` rewrites every part of every file, and
tests/cli/test_docs.py fails when one is not current. It lives beside the CLI because it reads the
CLI's parser (the option tables)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quadtrack.paths import ROOT

COMMAND = "python -m quadtrack.orchestration.commands.docs"

#: ``fmpy simulate``'s counterpart of each ``quadtrack simulate`` option ("–": none)
FMPY_COUNTERPART = {
    "--start-time": "`--start-time`", "--stop-time": "`--stop-time`",
    "--step": "`--step-size` (fixed-step solvers)", "--output-interval": "`--output-interval`",
    "--start-values": "`--start-values`", "--output-variables": "`--output-variables`",
    "--input-file": "`--input-file`", "--output-file": "`--output-file`",
    "--validate": "`--validate`", "--show-plot": "`--show-plot`",
    "--debug-logging": "`--debug-logging`", "--fmi-logging": "`--fmi-logging`",
    "--parameters": "–", "--mode": "–", "--max-retries": "–", "--quiet": "–",
    "--plot-file": "–", "--qualified-names": "–", "--limit": "–", "--rate": "–",
}


def _cell(text) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(head, rows) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# -- README.md: the catalog -------------------------------------------------------------------
def blocks_markdown() -> str:
    """Every registered block: its kind, what it is, and its native twin if it has one."""
    from quadtrack.fmus.blocks import entries
    from quadtrack.fmus.native.build import TWIN_BY_NAME

    rows = []
    for e in entries():
        twin = TWIN_BY_NAME.get(e.name)
        rows.append([f"`{e.name}`", e.block.kind, e.block.description,
                     f"`{twin.model_identifier}.fmu`" if twin else "none (Python only)"])
    return _table(["block (`<block>.fmu`)", "kind", "what it is", "native twin"], rows)


# -- docs/fmus.md: the call sequence -------------------------------------------------------
#: the rows of the call-sequence table: (the calls in words, the entry of fmus/states.py)
_SEQUENCE_ROWS = (
    ("`fmi2SetupExperiment`", "SetupExperiment"),
    ("`fmi2EnterInitializationMode`", "EnterInitializationMode"),
    ("`fmi2ExitInitializationMode`", "ExitInitializationMode"), ("`fmi2DoStep`", "DoStep"),
    ("set a fixed parameter", "SetFixedParameter"),
    ("set a tunable parameter, set an input", "SetValues"),
    ("`fmi2GetReal`, `fmi2GetInteger`", "GetValues"), ("`fmi2Terminate`", "Terminate"),
    ("`fmi2Reset`", "Reset"), ("`fmi2GetFMUstate`", "GetFMUState"),
    ("`fmi2SetFMUstate`", "SetFMUState"),
)


def call_sequence_markdown() -> str:
    """The Co-Simulation call sequence of fmus/states.py: per call, the states where it is
    allowed (✓) and the state it leads to."""
    from quadtrack.fmus import states

    names = [states.NAMES[2][s] for s in states.CO_SIMULATION]
    rows = []
    for words, key in _SEQUENCE_ROWS:
        call = states.CALLS[key]
        to = ("(where it was)" if call.to is None else "the state's"
              if call.to == states.SAVED else states.NAMES[2][call.to])
        rows.append([words, *("✓" if s in call.allowed else "–" for s in states.CO_SIMULATION),
                     to])
    return _table(["call", *names, "leads to"], rows)


def systems_markdown() -> str:
    from ..catalog import shipped

    return _table(["system", "what it is"], [[f"`{n}`", line] for n, line in shipped().items()])


def parameter_sets_markdown() -> str:
    from ..catalog import parameter_set_lines

    return _table(["parameter set", "what it sets"],
                  [[f"`{n}`", line] for n, line in parameter_set_lines().items()])


def specs_markdown() -> str:
    from ..catalog import spec_lines

    return _table(["campaign spec", "systems; what it varies; runs"],
                  [[f"`{n}`", line] for n, line in spec_lines().items()])


# -- docs/variables.md ------------------------------------------------------------------------
def variables_page() -> str:
    from ..analysis.variables import variables_markdown

    return variables_markdown(link_prefix="")


# -- docs/cli.md ------------------------------------------------------------------------------
def _portable(text: str) -> str:
    """A help text without this machine's folders: the FMU folder named for what it is, a
    folder of the checkout relative to it."""
    from quadtrack.paths import BUILD_DIR

    text = text.replace(str(BUILD_DIR), "the FMU folder: fmus/build in a checkout, "
                        "~/.cache/quadtrack/fmus after pip install, $QUADTRACK_HOME/fmus if set")
    return text.replace(f"{ROOT}/", "")


def _option_rows(sub: argparse.ArgumentParser, fmpy: bool) -> list[list[str]]:
    rows = []
    fmt = sub._get_formatter()
    for a in sub._actions:
        if a.dest == "help":
            continue
        if a.option_strings:
            name = next(o for o in a.option_strings if o.startswith("--"))
            metavar = "" if a.nargs == 0 else " " + (
                " ".join(a.metavar) if isinstance(a.metavar, tuple) else
                a.metavar or (f"{{{','.join(map(str, a.choices))}}}" if a.choices else
                              a.dest.upper()))
            shown = f"`{', '.join(a.option_strings)}{metavar}`"
        else:
            shown = f"`{a.metavar or a.dest.upper()}`"
            name = None
        text = _portable(fmt._get_help_string(a) % {"default": a.default})
        row = [shown, text]
        if fmpy:
            row.append(FMPY_COUNTERPART.get(name, "–") if name else "the FMU argument")
        rows.append(row)
    return rows


def cli_markdown() -> str:
    """Every subcommand: its one-line help and a table of its arguments and options."""
    from .. import cli

    top = cli.parser()
    subs = next(a for a in top._actions if a.dest == "command")
    helps = {c.dest: c.help for c in subs._choices_actions}
    parts = []
    for name, sub in subs.choices.items():
        fmpy = name == "simulate"
        head = ["argument or option", "what it does"] + (["`fmpy simulate`"] if fmpy else [])
        rows = _option_rows(sub, fmpy)
        parts += [f"### `quadtrack {name}`", "", f"{helps[name][0].upper()}{helps[name][1:]}.",
                  "", _table(head, rows) if rows else "No arguments or options."]
        parts.append("")
    return "\n".join(parts).rstrip()


# -- the files and their parts ----------------------------------------------------------------
#: file (relative to the repository) -> (part name, generator) of each generated part
PARTS = {
    "README.md": (("BLOCKS", blocks_markdown), ("SYSTEMS", systems_markdown),
                  ("PARAMETER SETS", parameter_sets_markdown),
                  ("CAMPAIGN SPECS", specs_markdown)),
    "docs/variables.md": (("VARIABLES", variables_page),),
    "docs/fmus.md": (("CALL SEQUENCE", call_sequence_markdown),),
    "docs/cli.md": (("CLI", cli_markdown),),
}


def markers(name: str) -> tuple[str, str]:
    return f"<!-- BEGIN {name} ({COMMAND}) -->", f"<!-- END {name} -->"


def with_parts(text: str, parts) -> str:
    """``text`` with each part between its markers replaced by its generator's text."""
    for name, make in parts:
        begin, end = markers(name)
        if begin not in text or end not in text:
            raise ValueError(f"no {begin} ... {end} markers")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{begin}\n\n{make()}\n\n{end}{tail}"
    return text


def stale(root: Path = ROOT) -> list[str]:
    """The files whose generated parts are not current."""
    return [f for f, parts in PARTS.items()
            if with_parts((root / f).read_text(), parts) != (root / f).read_text()]


def write(root: Path = ROOT) -> list[Path]:
    """Rewrite every generated part of every file; the files changed."""
    changed = []
    for f, parts in PARTS.items():
        path = root / f
        old = path.read_text()
        new = with_parts(old, parts)
        if new != old:
            path.write_text(new)
            changed.append(path)
    return changed


def main() -> int:
    changed = write()
    print("\n".join(f"updated {p}" for p in changed) or "every generated part is current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
