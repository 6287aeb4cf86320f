"""What a back-end of the flight-code generator is: every part of the generator that differs between two
numeric forms of the same controller, owned by one object.

The pattern is that of a code generator's configuration classes (one class per target language that owns its
template folder, its printer and its options): a :class:`Backend` owns

* its name (``crmgen codegen --numeric NAME``, the manifest's ``numeric``, the record's keys);
* its templates: the source template and the header's partial (the paragraphs of ``controller.h.j2`` that
  differ, as macros), looked up in its own template folder before the shared one;
* its runtime part: the files of the runtime copied beside the generated modules with ``crm_runtime.h``;
* its analysis of an axis, when it needs one (the fixed back-end's range analysis and Q formats), what of it
  the design record keeps, and how it is rebuilt from the record;
* its IR fields: the limits (quantised as it stores them) and the rows of the step;
* its printer: how the emit stage spells its numbers and rows in C, and the context keys of its own;
* its Python reference model, on the numbers of its own IR, and how the design's inputs are given to it;
* what a consumer needs to know of it: ``integer`` (the API takes raw integers of the signals' Q formats),
  the manifest's entries of its own and the checks a manifest reader makes of them.

Module imports stay light (no numpy, no synthesis): the manifest reader, which the SIL's workers import, asks
the registry for the names. The methods import what they need.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from ... import resources

COMMON_RUNTIME_HEADER = "crm_runtime.h"    # the part of the runtime every back-end's code includes


@dataclass(frozen=True)
class Printer:
    """How a back-end's numbers and rows are spelled in C (the emit stage calls it; generator/codegen/emit_c.py
    holds the spellings both back-ends share).

    ``literal``: a number of the IR as stored (a limit, Theta's bound); ``wide``: a squared bound (dead-zone,
    Theta), in the type the step compares it in; ``row``: the C expression of one row of the IR; ``rows``: the
    IR keys that hold rows; ``scalar``: the C type of the API's signals and of the controller's state
    (``<prefix>_real_t``); ``wide_products``: ||s||^2 is summed in int64; ``extra(ir, ctx)``: the context
    keys of the back-end's own templates, set after the limits are printed."""

    literal: Callable[[Any], str]
    wide: Callable[[Any], str]
    row: Callable[[Any], str]
    rows: tuple[str, ...]
    scalar: str
    wide_products: bool = False
    extra: Callable[[dict, dict], None] | None = None


class Backend:
    """A numeric form of the generated controller. Subclass it, set the class attributes, implement
    :meth:`ir_fields`, :meth:`printer` and :meth:`quantised_model`, and give the module a ``BACKEND``
    instance (generator/codegen/backends/: found by the registry) or :func:`register` it."""

    name: str = ""
    order: int = 100                 # the registry's order (the first is the default back-end)
    description: str = ""
    integer: bool = False            # the API takes raw integers of the signals' Q formats (no float code)
    source_template: str = ""        # the controller's source template
    header_partial: str = ""         # the header's partial, imported by controller.h.j2 as ``backend``
    runtime_parts: tuple[str, ...] = ()   # its own runtime files, the header first

    # -- files -----------------------------------------------------------------------------------------------

    @property
    def template_dir(self) -> Path:
        """Where its templates are looked up first (then the shared templates/)."""
        return resources.folder("templates")

    @property
    def runtime_dir(self) -> Path:
        """Where its runtime part is (crm_runtime.h is always the shared runtime's)."""
        return resources.folder("c_runtime")

    @property
    def runtime_files(self) -> tuple[str, ...]:
        """The runtime files codegen copies beside the generated modules: the common header and its own part."""
        return (COMMON_RUNTIME_HEADER, *self.runtime_parts)

    @property
    def runtime_header(self) -> str:
        """The runtime header a generated module includes (it includes crm_runtime.h)."""
        return self.runtime_parts[0]

    def runtime_sources(self) -> list[str]:
        """The runtime's C sources, by name: what a build compiles beside the generated modules."""
        return [f for f in self.runtime_files if f.endswith(".c")]

    def runtime_path(self, name: str) -> Path:
        return (resources.folder("c_runtime") if name == COMMON_RUNTIME_HEADER else self.runtime_dir) / name

    def template_dirs(self) -> list[Path]:
        shared = resources.folder("templates")
        return [shared] if self.template_dir == shared else [self.template_dir, shared]

    def template_origin(self, template: str) -> str:
        """The template's folder and name, as the manifest gives it (``templates/controller_fixed.c.j2``)."""
        folder = next(d for d in self.template_dirs() if (d / template).is_file())
        return f"{folder.name}/{template}"

    def runtime_origin(self, name: str) -> str:
        return f"{self.runtime_path(name).parent.name}/{name} (copied)"

    # -- the analysis of an axis, and the design record ----------------------------------------------------------

    def analyse(self, d, st, recorded: dict | None = None):
        """The back-end's own analysis of an axis (None: it needs none); with ``recorded`` (the record's entry
        under the back-end's name) rebuilt from those numbers by exact operations. Raises CrmgenError when the
        analysis fails or the record holds its failure."""
        return None

    def recorded(self, analysis) -> dict | None:
        """What the design record keeps of the analysis, under the back-end's name (None: nothing)."""
        return None

    def record_summary(self, entry: dict) -> str | None:
        """One phrase of ``crmgen record``'s summary line of an axis, from the record's entry (None: none)."""
        return None

    # -- the IR ----------------------------------------------------------------------------------------------

    def state_entries(self, d, analysis) -> int:
        """Entries of the CRM state the controller stores (more than n where a realization lifts a pair)."""
        return d.n

    def ir_fields(self, d, st, analysis) -> dict:
        """The IR keys of the back-end: realization, limits, the rows of the step (generator/codegen/ir.py)."""
        raise NotImplementedError

    def api_signal(self, d, analysis, s: dict, vec: str, i: int, key: str) -> dict:
        """What the header's table of API signals adds to signal ``s`` (``vec``[``i``]; ``key``: y, z or u)."""
        return {}

    def api_rate(self, analysis, i: int) -> dict:
        """What the table adds to the rate limit of surface ``i``."""
        return {}

    def api_extra(self, analysis) -> dict:
        """What the table adds for the whole axis."""
        return {}

    # -- the emit stage --------------------------------------------------------------------------------------

    @property
    def printer(self) -> Printer:
        raise NotImplementedError

    # -- the reference model ---------------------------------------------------------------------------------

    def quantised_model(self, d, analysis, st):
        """(model, conv, scale): the Python model of the back-end's step on its own numbers (init, set_trim,
        step as generator/codegen/reference.py's models), ``conv(y, z)`` that gives it design-unit inputs, and
        the scale of its commands in deg."""
        raise NotImplementedError

    # -- what codegen reports, and what the manifest holds ----------------------------------------------------------

    def warnings(self, axis: str, analysis) -> list[str]:
        return []

    def manifest_axis(self, analysis) -> dict:
        """The back-end's own entries of a manifest axis."""
        return {}

    def summary(self, analysis) -> list[str]:
        """Lines ``crmgen codegen`` prints of an axis' analysis."""
        return []

    def check_manifest_axis(self, ax: dict, where: str, need: Callable) -> Any:
        """The manifest reader's check of the back-end's entries of an axis; returns the axis' ``formats``
        (or None). ``need(d, key, kind, where)`` fetches a key of a kind or raises ManifestError."""
        return ax.get("formats")

    def __repr__(self) -> str:
        return f"<back-end {self.name}>"
