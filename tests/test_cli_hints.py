"""Every command-line option an error message tells the user to pass exists: a one-line error
that says "export a part with --steps A:B (or --no-3d)" must not name a flag no command has
(it did: --no-3d was only a Python argument of export_html)."""

import argparse
import ast
import re
from pathlib import Path

import vlmnav_app
from vlmnav_app.cli import build_parser

OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]+")
ERRORS = {"UserError", "SceneError", "ConfigError", "RecordingError"}


def cli_options() -> set[str]:
    found: set[str] = set()

    def walk(parser: argparse.ArgumentParser) -> None:
        for action in parser._actions:  # argparse has no public walk over sub-commands
            found.update(s for s in action.option_strings if s.startswith("--"))
            if isinstance(action, argparse._SubParsersAction):
                for sub in action.choices.values():
                    walk(sub)

    walk(build_parser())
    return found


def error_texts():
    """(file, text) of every string constant inside a call of one of the error types."""
    root = Path(vlmnav_app.__file__).parent
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", None)) in ERRORS:
                for inner in ast.walk(node):
                    if isinstance(inner, ast.Constant) and isinstance(inner.value, str):
                        yield path.relative_to(root.parent), inner.value


def test_every_option_an_error_names_exists():
    options = cli_options()
    assert {"--steps", "--out", "--scene"} <= options  # the walk reaches the sub-commands
    named = [(str(path), flag) for path, text in error_texts() for flag in OPTION.findall(text)]
    assert len(named) > 20  # errors do name options: the scan sees them
    missing = sorted({(path, flag) for path, flag in named if flag not in options})
    assert not missing, f"error messages name options no command has: {missing}"
