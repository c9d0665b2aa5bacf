"""The argparse pieces of ``quadtrack``'s parser: a help formatter that states every default,
and list options that give back a positional argument they swallowed. A module of its own
because :mod:`quadtrack.orchestration.cli` imports nothing heavy at its top (the signal
handlers go on first); the parser imports this."""

from __future__ import annotations

import argparse


class Help(argparse.RawDescriptionHelpFormatter):
    """Every option's help ends with its default, unless the help already names it or there
    is none to show (a flag, or None: the help then says what happens without the option)."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        shown = not (d is None or d is argparse.SUPPRESS or d == [] or action.nargs == 0)
        if shown and action.option_strings and "default" not in text:
            text += " (default: %(default)s)"
        return text


class Words(argparse.Action):
    """A list option (``nargs``), remembered as the last one given: a positional argument
    written after it is taken back from its words (:func:`positional_after_list`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if self.const == "append":
            setattr(namespace, self.dest, [*(getattr(namespace, self.dest) or []), values])
        else:
            setattr(namespace, self.dest, values)
        namespace._last_list = (self.dest, self.const == "append")


def positional_after_list(p: argparse.ArgumentParser, args, dest: str, belongs=None) -> None:
    """``quadtrack simulate --parameters heavy pcstsm``: the list option took the positional
    ``dest`` as one of its words; give it back (the last word of the last list option),
    unless ``belongs(option dest, word)`` says the word is the option's own."""
    if getattr(args, dest, None) is not None:
        return
    last = getattr(args, "_last_list", None)
    words = getattr(args, last[0]) if last else None
    group = words[-1] if words and last[1] else words
    if not group or (belongs is not None and belongs(last[0], group[-1])):
        p.error(f"the following arguments are required: {dest}")
    setattr(args, dest, group.pop())
    if last[1] and not group:
        words.pop()


__all__ = ["Help", "Words", "positional_after_list"]
