"""The command line's help (issue 26): every option and argument of every command says what it
is, no help text says a thing twice, and every command that reads a mechanism takes --strict,
--symbolic and --max-input, as README says."""

from __future__ import annotations

import argparse
import pydoc

import calcgraph
from calcgraph.cli import make_parser


def _commands(parser: argparse.ArgumentParser, name: str = "calcgraph"):
    """(name, parser) of every command and subcommand."""
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub, p in action.choices.items():
                yield from _commands(p, f"{name} {sub}")


def test_every_option_has_help_text():
    missing = [f"{name} {a.option_strings or a.dest}" for name, p in _commands(make_parser())
               for a in p._actions if not a.help and not isinstance(a, argparse._SubParsersAction)]
    assert not missing, missing


def test_no_help_text_says_a_thing_twice():
    for name, p in _commands(make_parser()):
        for a in p._actions:
            parts = [t.strip() for t in (a.help or "").replace(" or ", ",").split(",")]
            phrases = [t for t in parts if len(t) >= 12]  # "a pipeline TOML file", not "best"
            assert len(phrases) == len(set(phrases)), (name, a.help)


def test_every_command_that_reads_a_mechanism_takes_strict_symbolic_and_max_input():
    for name, p in _commands(make_parser()):
        dests = {a.dest for a in p._actions}
        if "mechanism" in dests:
            assert {"strict", "symbolic", "max_input"} <= dests, name
        if "directory" in dests or "study" in dests:
            assert "max_input" in dests, name


def test_help_of_the_package_shows_the_api_first_and_briefly():
    text = pydoc.render_doc(calcgraph, renderer=pydoc.plaintext)
    description = text.split("DESCRIPTION", 1)[1].split("PACKAGE CONTENTS", 1)[0]
    for name in ("load(", "build(", "report(", "evaluate(", "emit(", "save(", "open(", "resolve_pipeline("):
        assert name in description, name
    assert len(text.splitlines()) < 130 and "__attrs_attrs__" not in text
