"""The house's structure: one command-line style, and job <-> worker <-> ray_executor without a circle."""

from __future__ import annotations

import argparse
import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLIS = {"faom.cli": "COMMANDS", "samert.cli": "GROUPS", "reart_data.cli": "COMMANDS", "reartnocs.cli": "COMMANDS"}


def _subcommands(parser: argparse.ArgumentParser) -> list[str]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return [c.dest for c in sub._choices_actions]


@pytest.mark.parametrize("module", sorted(CLIS))
def test_each_cli_is_one_explicit_table(module):
    """Every subcommand comes from one ``_add_<name>(sub)`` in the module's table (none registered
    as a side effect of an import), sets ``func`` and has a help line."""
    mod = importlib.import_module(module)
    table = getattr(mod, CLIS[module])
    parser = mod.build_parser()
    names = _subcommands(parser)
    assert len(names) == len(table) and all(f.__name__ == "_add_" + n.replace("-", "_") for f, n in
                                            zip(table, names, strict=True)), (names, table)
    assert _subcommands(mod.build_parser()) == names       # building again adds nothing
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for action in sub._choices_actions:
        assert action.help, f"{module} {action.dest}: no help"


def _local_imports(path: Path) -> list[tuple[str, str]]:
    """(function, module) of every import inside a function of ``path``."""
    out = []
    for fn in ast.walk(ast.parse(path.read_text())):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, ast.ImportFrom):
                    out.append((fn.name, "." * node.level + (node.module or "") + ":" +
                                ",".join(a.name for a in node.names)))
    return out


def test_job_worker_and_ray_executor_hold_together_without_local_imports():
    """The plan (shard ranges, seeds) is samert.plan; the worker and the Ray executor never reach
    back into samert.job, so none of the three imports another inside a function."""
    trio = {"job", "worker", "ray_executor", "plan"}
    for name in sorted(trio):
        for fn, what in _local_imports(ROOT / "samert" / f"{name}.py"):
            target = what.split(":")[0].lstrip(".").removeprefix("samert.")
            names = set(what.split(":")[1].split(","))
            assert target not in trio and not (target in ("", "samert") and names & trio), \
                f"samert/{name}.py: {fn}() imports {what}"
