"""The ``crmgen`` command line.

Each subcommand lives in its own module, registered in the entry-point group ``crmgen.commands`` by the
package it belongs to (pyproject.toml), which provides ``register(subparsers)``: it adds its parser and sets
``func`` (called with the parsed arguments, returning an exit code). Modules keep heavy imports (cvxpy,
matplotlib, the plant) inside ``func`` so that ``crmgen --help`` stays fast.

Exit codes: 0 success, 1 a check or run failed (e.g. certificate), 2 bad input (design file, assumption).
Every :class:`generator.errors.CrmgenError` is printed as one line ``crmgen: <message>``, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from . import __version__
from .errors import CrmgenError

# The entry-point group in which each package registers its subcommand modules (pyproject.toml): the command
# line names no package but its own, so generator depends on neither sil nor review.
COMMAND_GROUP = "crmgen.commands"


def subcommand_modules() -> list[str]:
    """The modules of the registered subcommands, by entry name (the order of `crmgen --help`; the metadata of
    an installation keeps no other). In a checkout (pyproject.toml beside
    the package) the checkout's own declaration, so that a stale installation's metadata cannot hide a command;
    installed, the distribution's entry points."""
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if pyproject.is_file():
        import tomllib

        with pyproject.open("rb") as f:
            project = tomllib.load(f).get("project", {})
        if project.get("name") == "crmgen":
            group = project.get("entry-points", {}).get(COMMAND_GROUP, {})
            return [group[name] for name in sorted(group)]
    from importlib.metadata import entry_points

    return [ep.value for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda ep: ep.name)]


# The optional dependencies (pyproject.toml's extras) by the top-level module a command imports from them.
EXTRA_OF_MODULE = {"cantools": "sil", "can": "sil", "pymavlink": "sil", "cffi": "sil", "pycparser": "sil",
                   "platformdirs": "sil", "tomlkit": "sil", "jsbsim": "jsbsim", "dask": "campaign",
                   "distributed": "campaign", "tqdm": "campaign", "markdown": "report"}


def missing_extra(exc: ModuleNotFoundError, command: str | None) -> str | None:
    """The one-line message for a command that needs an extra this installation lacks, else None."""
    top = (exc.name or "").split(".")[0]
    extra = EXTRA_OF_MODULE.get(top)
    if extra is None:
        return None
    return (f"crmgen {command or ''} needs the optional dependencies '{extra}' (module {top} is not installed): "
            f"pip install 'crmgen[{extra}]'").replace("crmgen  needs", "crmgen needs")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="crmgen", description="CRM adaptive output-feedback flight-code generator")
    parser.add_argument("--version", action="version", version=f"crmgen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in subcommand_modules():
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and name.startswith(exc.name):
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CrmgenError as exc:
        print(f"crmgen: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:
        msg = missing_extra(exc, args.command)
        if msg is None:
            raise
        print(f"crmgen: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("crmgen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:                 # the reader of stdout went away (`crmgen ... | head`): not an error
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
