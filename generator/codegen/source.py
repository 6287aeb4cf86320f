"""Where codegen gets its design object: ``generator.design.run``, the dict of ``crmgen design --json``.

Codegen consumes only that object; it never re-runs any part of the synthesis its own way.
"""

from __future__ import annotations


def load_design(path: str) -> dict:
    """The design object of a design file (its keys: generator/design.py)."""
    from ..design import run

    return run(path)
