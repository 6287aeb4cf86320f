"""Build the SIL flight computer: codecs from the bus definitions, the axis adapter, and gcc.

Everything lands in one build directory (``build/sil/<numeric>/`` by default), never in the repository:

- ``can/ghv.dbc``: the bus database of this design: ``sil/can/ghv.dbc`` with the scale of every surface's
  command and position (and rate) chosen from the design's travel (:func:`design_database`), so that the bus
  encodes every command the flight code can emit; ``can/ghv.h, ghv.c``: ``cantools generate_c_source
  --use-round --use-float`` of it;
- ``mavlink/``: mavgen's C headers of ``sil/mavlink/crmgen.xml`` (which includes pymavlink's common.xml),
  and ``pymav/crmgen.py``, the Python side from the same XML;
- ``fcu_axes.c``: rendered from ``sil/fcu/fcu_axes.c.j2`` and the codegen manifest (which axis drives which
  surface, which sensor feeds which output);
- ``libfcu.so`` (in-process mode, loaded with cffi) and ``fcu_sil`` (separate-process mode, MAVLink HIL).

A stamp file holds the SHA-256 of every input and of the compiler command; an unchanged build is skipped.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from generator import cdecl, contract, resources
from generator.codegen import backends
from generator.codegen.literals import f32_literal
from generator.errors import CrmgenError

SIL = resources.package_folder("sil")
DBC = SIL / "can" / "ghv.dbc"
DIALECT = SIL / "mavlink" / "crmgen.xml"
FCU_DIR = SIL / "fcu"
# The FCU application, by job (sil/fcu/fcu_internal.h says which file does what); fcu_main.c is the HIL
# process around it, linked into fcu_sil only.
FCU_SOURCES = [FCU_DIR / f for f in ("fcu.c", "fcu_can.c", "fcu_gcs.c", "fcu_surface.c", "fcu_time.c")]
FCU_HEADERS = [FCU_DIR / f for f in ("fcu.h", "fcu_internal.h", "fcu_axes.h")]
RUNTIME = resources.folder("c_runtime")

# Our C (the FCU layer, its adapter) and the generated controllers: the flags firmware would use. The codecs
# that cantools and mavgen generate are included as system headers (-isystem) and cantools' ghv.c is compiled
# with plain -Wall: their style is theirs.
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-fno-fast-math", "-ffp-contract=off"]
CFLAGS_STRICT = ["-Wall", "-Wextra", "-Werror", "-pedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow"]
CFLAGS_CODEC = ["-Wall"]

# Sensor signals and set-points of the FCU, read from sil/fcu/fcu_axes.h (FCU_SIG_P ... -> "p", ...): the names
# a design uses for its measured and regulated outputs, in the order of the C arrays.
FCU_AXES_H = FCU_DIR / "fcu_axes.h"
SIGNALS = cdecl.names(FCU_AXES_H, "FCU_SIG_", "FCU_N_SIG")
COMMANDS = cdecl.names(FCU_AXES_H, "FCU_CMD_", "FCU_N_CMD")
# Surfaces in bus order, by the names of the design files, and their tags (FCU_SURF_<tag>, the DBC's names).
SURFACES = ("elevator", "aileron", "rudder")
SURFACE_TAGS = {"elevator": "ELEV", "aileron": "AIL", "rudder": "RUD"}
if tuple(SURFACE_TAGS[s].lower() for s in SURFACES) != cdecl.names(FCU_AXES_H, "FCU_SURF_", "FCU_N_SURF"):
    raise CrmgenError(f"{FCU_AXES_H}: FCU_SURF_* are not {', '.join(SURFACE_TAGS.values())} in this order")


class BuildError(CrmgenError, RuntimeError):
    """The SIL flight computer could not be built (missing tool, compiler error, unusable manifest)."""


@dataclass(frozen=True)
class Build:
    """Paths of one build of the SIL flight computer."""

    out: Path
    gen: Path
    lib: Path
    exe: Path
    pymav: Path
    manifest: dict
    dbc: Path = DBC                 # the bus database of this build (design_database)

    @property
    def numeric(self) -> str:
        return str(self.manifest.get("numeric") or backends.default().name)


def run_tool(cmd: list[str], what: str, error: type[Exception] = BuildError) -> None:
    """Run ``cmd``; on a non-zero exit raise ``error`` with its first line that says "error" (or its first)."""
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        err = (proc.stderr or proc.stdout).strip().splitlines()
        first = next((ln for ln in err if "error" in ln.lower()), err[0] if err else "")
        raise error(f"{what} failed: {first.strip()}")


def period_us(manifest: dict) -> int:
    """The flight code's sample period in whole microseconds (the FCU's and the lockstep loop's time unit): the
    manifest's period_us, which codegen wrote from a rate checked when the design file was read."""
    return contract_of(manifest).period_us


def contract_of(manifest: dict, where: str = "manifest.json", error: type[Exception] = BuildError) -> contract.Manifest:
    """The checked view (generator/contract.py) of a manifest already loaded; ``error`` with its one-line
    message if it is not a schema-3 manifest."""
    try:
        return contract.parse(manifest, where)
    except contract.ManifestError as exc:
        raise error(str(exc)) from None


def check_dbc(db) -> None:
    """Every frame carries COUNTER in bits 48-51 and CHECKSUM in byte 7 (little endian), as fcu_can.c assumes."""
    for msg in db.messages:
        sig = {s.name: s for s in msg.signals}
        where = f"{DBC.relative_to(SIL.parent)}: {msg.name}"
        if msg.length != 8:
            raise BuildError(f"{where}: frames must be 8 bytes, got {msg.length}")
        c, k = sig.get("COUNTER"), sig.get("CHECKSUM")
        if c is None or (c.start, c.length, c.byte_order) != (48, 4, "little_endian"):
            raise BuildError(f"{where}: COUNTER must be bits 48-51, little endian")
        if k is None or (k.start, k.length, k.byte_order) != (56, 8, "little_endian"):
            raise BuildError(f"{where}: CHECKSUM must be byte 7, little endian")


BUS_STEPS = (1.0, 2.0, 5.0)


def bus_scale(limit: float, counts: int = 32767, finest: float = 1e-3) -> float:
    """The scale of a signed 16-bit bus signal that encodes +-``limit``: the finest of 1, 2 and 5 times a power of
    ten, not finer than ``finest``, with ``counts`` steps reaching it."""
    import math

    need = max(float(limit), 0.0) / counts
    scale = finest
    while scale < need * (1.0 - 1e-12):
        exp = math.floor(math.log10(scale) + 1e-9)
        steps = [m * 10.0 ** exp for m in BUS_STEPS] + [10.0 ** (exp + 1)]
        scale = next(v for v in steps if v > scale * (1.0 + 1e-9))
    return float(f"{scale:.12g}")


def design_database(manifest: dict, where: str = "manifest.json"):
    """The bus database of a design: the template ``sil/can/ghv.dbc`` with the scale and range of each surface's
    command (SRV_CMD_* CMD), position (SRV_FB_* POS) and rate (SRV_FB_* RATE) chosen from the travel and rate
    limit the design gives it (:func:`bus_scale`; a surface no axis drives keeps the template's). The template's
    0.001 deg covers travels up to 32.767 deg; a design with more gets a coarser step, never a clamp."""
    import cantools
    from cantools.database.conversion import BaseConversion

    db = cantools.database.load_file(str(DBC))
    if not isinstance(db, cantools.database.can.Database):
        raise CrmgenError(f"{DBC}: not a CAN database")
    m = contract_of(manifest, where)
    travel: dict[str, float] = {}
    rate: dict[str, float] = {}
    for axis in m.axes:
        for sig in axis.signals["u"]:
            travel[sig["name"]] = max(travel.get(sig["name"], 0.0), abs(float(sig["min"])), abs(float(sig["max"])))
            rate[sig["name"]] = max(rate.get(sig["name"], 0.0), abs(float(sig["rate_max"])))
    for surface, tag in SURFACE_TAGS.items():
        if surface not in travel:
            continue
        for msg, name, limit, finest in ((f"SRV_CMD_{tag}", "CMD", travel[surface], 1e-3),
                                         (f"SRV_FB_{tag}", "POS", travel[surface], 1e-3),
                                         (f"SRV_FB_{tag}", "RATE", 2.0 * rate[surface], 1e-2)):
            signal = db.get_message_by_name(msg).get_signal_by_name(name)
            scale = bus_scale(limit, finest=finest)
            signal.conversion = BaseConversion.factory(scale=scale, offset=0, is_float=False)
            signal.minimum, signal.maximum = float(f"{-32768 * scale:.12g}"), float(f"{32767 * scale:.12g}")
    return db


def load_manifest(gen: Path, error: type[Exception] = BuildError) -> dict:
    """The codegen manifest of the flight code in ``gen``, checked by the one reader (generator/contract.py);
    ``error`` if it is missing, not JSON or not a schema-3 manifest. Returned as the parsed JSON object."""
    try:
        return contract.read(Path(gen) / "manifest.json").raw
    except contract.ManifestError as exc:
        raise error(str(exc)) from None


def template_env(*folders: Path):
    """The Jinja environment the C templates of ``folders`` are rendered with (strict, block whitespace
    trimmed)."""
    import jinja2

    return jinja2.Environment(loader=jinja2.FileSystemLoader([str(f) for f in folders]),
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True)


def axes_ir(manifest: dict, where: str) -> list[dict]:
    """The adapter's view of each axis: its index in the manifest, prefix, and the index into the FCU's
    signals/surfaces/commands."""
    out = []
    m = contract_of(manifest, where)
    for k, axis in enumerate(m.axes):
        name, ax, sig = axis.name, axis.raw, axis.signals
        outs, ins, regs = axis.names("y"), axis.names("u"), axis.names("z")
        for label, names, known in (("y", outs, SIGNALS), ("u", ins, SURFACES),
                                    ("z", regs, COMMANDS)):
            for n in names:
                if n not in known:
                    raise BuildError(f"{where}: axes[{k}].signals.{label}: {n!r} ({name} axis) is not one the "
                                     f"FCU provides ({', '.join(known)})")
        out.append({
            "index": k, "name": name, "role": axis.role, "prefix": ax["prefix"], "PREFIX": ax["prefix"].upper(),
            "y_sig": [SIGNALS.index(n) for n in outs],
            "u_surf": [SURFACES.index(n) for n in ins],
            "z_cmd": [COMMANDS.index(n) for n in regs],
            "z_sig": [SIGNALS.index(n) for n in regs],
            "cmd_min": [s["cmd_min"] for s in sig["z"]],
            "cmd_max": [s["cmd_max"] for s in sig["z"]],
        })
    return out


def _indent(text: str, width: int) -> str:
    """``text`` without its leading and trailing white space, every line that is not blank indented by
    ``width`` spaces."""
    return "\n".join(" " * width + line if line else line for line in text.strip().splitlines())


def adapter_backend(numeric: str) -> backends.Backend:
    """The back-end of the generated code, if the adapter speaks its API: float signals in design units, or raw
    int32 signals of Q formats (``integer``); BuildError otherwise."""
    backend = backends.get(numeric)
    scalar = backend.printer.scalar
    if scalar != ("int32_t" if backend.integer else "float"):
        raise BuildError(f"back-end {numeric}: its signals are {scalar}; the FCU's adapter passes float signals "
                         "in design units or raw int32 signals of Q formats")
    return backend


def adapter_blocks(env, axes: list[dict], numeric: str, width: int, **names: str) -> dict[str, str]:
    """The C the FCU's adapter and the campaign's batch step share (the macros of sil/fcu/fcu_axes_common.j2)
    as finished strings for their templates: ``conversions`` (at column 0), ``init`` and ``step`` (indented by
    ``width`` spaces). ``names``: the C expressions the macros place (ctl, y_trim, u_trim, z_trim, refused,
    sig, cmd, adapt, u_deg) and ``record``, the adapter's partial that records an axis after its step."""
    common = env.get_template("fcu_axes_common.j2").make_module(
        {"axes": axes, "integer": adapter_backend(numeric).integer, **names})
    return {"conversions": str(common.conversions()), "init": _indent(str(common.init()), width),
            "step": _indent(str(common.step()), width)}


def _render_axes(manifest: dict, where: str) -> str:
    env = template_env(FCU_DIR)
    axes = axes_ir(manifest, where)
    numeric = contract_of(manifest, where).numeric
    cmd_min, cmd_max = [0.0] * len(COMMANDS), [0.0] * len(COMMANDS)
    for ax in axes:
        for i, c in enumerate(ax["z_cmd"]):
            cmd_min[c], cmd_max[c] = float(ax["cmd_min"][i]), float(ax["cmd_max"][i])
    m = contract_of(manifest, where)
    roles = {"lon": m.index("longitudinal"), "lat": m.index("lateral")}
    sha = m.design_sha256
    db = design_database(manifest, where)
    can_cmd_max = [db.get_message_by_name(f"SRV_CMD_{SURFACE_TAGS[s]}").get_signal_by_name("CMD").maximum
                   for s in SURFACES]
    blocks = adapter_blocks(env, axes, numeric, 4, ctl="ctl_", y_trim="y_trim", u_trim="u_trim_deg",
                            z_trim="z_trim", refused="refused", sig="sig", cmd="cmd", adapt="adapt", u_deg="u_deg",
                            record="fcu_axes_record.j2")
    # the same step on the baseline copy of each axis during a fade (fcu_axes.c.j2), into u_bl
    fade = adapter_blocks(env, axes, numeric, 8, ctl="ctl_bl_", y_trim="y_trim", u_trim="u_trim_deg",
                          z_trim="z_trim", refused="refused", sig="sig", cmd="cmd", adapt="0u", u_deg="u_bl",
                          record="fcu_axes_record_fade.j2")
    return env.get_template("fcu_axes.c.j2").render(step_fade=fade["step"],
        design_sha256=[", ".join(f"0x{sha[i + j:i + j + 2]}u" for j in range(0, 16, 2)) for i in range(0, 64, 16)],
        axes=axes, later_axes=axes[1:], n_axes=len(axes), numeric=numeric,
        numeric_fixed=int(adapter_backend(numeric).integer),
        cmd_min=", ".join(map(f32_literal, cmd_min)), cmd_max=", ".join(map(f32_literal, cmd_max)),
        can_cmd_max=", ".join(map(f32_literal, can_cmd_max)),
        lon_index=roles["lon"], lat_index=roles["lat"], **blocks)


def _sha(paths: list[Path], extra: str) -> str:
    h = hashlib.sha256(extra.encode())
    for p in sorted(paths):
        h.update(str(p.relative_to(SIL) if p.is_relative_to(SIL) else p).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def _mavlink_xml_dir() -> Path:
    import pymavlink

    return Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"


INCLUDED_XML = ("common.xml", "standard.xml", "minimal.xml")   # what crmgen.xml includes, and they in turn


def dialect_xml(dest: Path) -> Path:
    """``sil/mavlink/crmgen.xml`` and the message definitions it includes (common.xml, which includes
    standard.xml and minimal.xml; from the installed pymavlink) side by side in ``dest``: mavgen looks for
    an include in the folder of the file that includes it. Returns the path of the dialect's copy."""
    dest.mkdir(parents=True, exist_ok=True)
    for name in INCLUDED_XML:
        shutil.copyfile(_mavlink_xml_dir() / name, dest / name)
    shutil.copyfile(DIALECT, dest / DIALECT.name)
    return dest / DIALECT.name


def mavgen(xml: Path, lang: str, out: Path) -> None:
    """pymavlink's mavgen on ``xml`` (MAVLink 2): ``lang`` "C" (headers into the folder ``out``) or "Python3"
    (the module file ``out``)."""
    run_tool([sys.executable, "-m", "pymavlink.tools.mavgen", f"--lang={lang}", "--wire-protocol=2.0",
              "-o", str(out), str(xml)], f"mavgen ({lang})")


SANITIZE = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer", "-g"]


def build(gen: Path, out: Path, cc: str = "gcc", sanitize: bool = False) -> Build:
    """Generate the codecs and compile the FCU against the generated flight code in ``gen``.

    ``sanitize``: build with AddressSanitizer and UndefinedBehaviorSanitizer, aborting on the first finding
    (the separate-process executable then dies and the HIL link reports it).

    Raises
    ------
    BuildError
        Missing manifest, a signal the FCU cannot feed, a failing code generator or compiler.
    """
    gen, out = Path(gen), Path(out)
    manifest = load_manifest(gen)
    where = str(gen / "manifest.json")
    # The C sources the manifest lists: the generated modules and the copy of its back-end's runtime that codegen
    # wrote beside them, the one the code was made for. A listed file that is not there comes from c_runtime/.
    c_gen, runtime_c = [], []
    for name in contract_of(manifest, where).sources:
        if (gen / name).exists():
            c_gen.append(gen / name)
        elif (RUNTIME / name).exists():
            runtime_c.append(RUNTIME / name)
        else:
            raise BuildError(f"{where}: lists {name}, which is neither in {gen} nor in {RUNTIME}")
    if not c_gen:
        raise BuildError(f"{gen}: no generated C files")
    fcu_src = [*FCU_SOURCES, *FCU_HEADERS, *sorted(FCU_DIR.glob("*.j2")), FCU_DIR / "fcu_main.c"]
    inputs = [DBC, DIALECT, *fcu_src, *c_gen, *sorted(gen.glob("*.h")), gen / "manifest.json", *runtime_c]
    import cantools
    import pymavlink

    key = _sha(inputs, json.dumps([cc, CFLAGS, CFLAGS_STRICT, sanitize, cantools.__version__, pymavlink.__version__,
                                   Path(__file__).read_text()]))
    b = Build(out=out, gen=gen, lib=out / "libfcu.so", exe=out / "fcu_sil", pymav=out / "pymav",
              manifest=manifest)
    out.mkdir(parents=True, exist_ok=True)
    # One build of a folder at a time: a second process asking for the same build waits, then finds the stamp.
    with open(out / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return _build(b, key, manifest, where, c_gen, runtime_c, cc, sanitize)


def _build(b: Build, key: str, manifest, where: str, c_gen: list, runtime_c: list, cc: str, sanitize: bool) -> Build:
    """build()'s work, under its lock: skipped when the stamp holds ``key``."""
    out, gen = b.out, b.gen
    stamp = out / "build.stamp"
    if stamp.exists() and stamp.read_text() == key and b.lib.exists() and b.exe.exists():
        return dataclasses.replace(b, dbc=out / "can" / DBC.name)
    if shutil.which(cc) is None:
        raise BuildError(f"{cc}: compiler not found (run `make setup-sil`)")

    db = design_database(manifest, where)
    check_dbc(db)
    can_dir = out / "can"
    can_dir.mkdir(exist_ok=True)
    b = dataclasses.replace(b, dbc=can_dir / DBC.name)
    b.dbc.write_text(db.as_dbc_string())
    run_tool([sys.executable, "-m", "cantools", "generate_c_source", "--use-round", "--use-float",
              "-o", str(can_dir), str(b.dbc)], "cantools generate_c_source")

    xml = dialect_xml(out / "mavlink_xml")
    mav_dir = out / "mavlink"
    if mav_dir.exists():
        shutil.rmtree(mav_dir)
    mavgen(xml, "C", mav_dir)
    b.pymav.mkdir(exist_ok=True)
    mavgen(xml, "Python3", b.pymav / "crmgen.py")

    (out / "fcu_axes.c").write_text(_render_axes(manifest, where))

    inc = ["-I", str(FCU_DIR), "-I", str(gen), *([] if not runtime_c else ["-I", str(RUNTIME)]),
           "-isystem", str(can_dir), "-isystem", str(mav_dir)]
    obj_dir = out / "obj"
    obj_dir.mkdir(exist_ok=True)
    objs = []
    for src in [*FCU_SOURCES, out / "fcu_axes.c", *c_gen, *runtime_c, can_dir / "ghv.c",
                FCU_DIR / "fcu_main.c"]:   # fcu_main.c last: libfcu.so is every object but it
        obj = obj_dir / (src.stem + ".o")
        warn = CFLAGS_CODEC if src.parent == can_dir else CFLAGS_STRICT
        san = SANITIZE if sanitize else []
        run_tool([cc, *CFLAGS, *san, *warn, *inc, "-c", str(src), "-o", str(obj)], f"gcc {src.name}")
        objs.append(str(obj))
    san = SANITIZE if sanitize else []
    run_tool([cc, *san, "-shared", *objs[:-1], "-lm", "-o", str(b.lib)], "gcc (libfcu.so)")
    run_tool([cc, *san, *objs, "-lm", "-o", str(b.exe)], "gcc (fcu_sil)")
    stamp.write_text(key)
    return b


def codegen(design: Path, gen: Path, numeric: str) -> None:
    """Generate the flight code of ``design`` into ``gen`` with ``crmgen codegen`` (its own directory)."""
    crmgen = Path(sys.executable).with_name("crmgen")
    cmd = [str(crmgen) if crmgen.exists() else "crmgen", "codegen", str(design), "-o", str(gen),
           "--numeric", numeric]
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ})
    if proc.returncode != 0:
        msg = (proc.stderr or proc.stdout).strip().splitlines()
        last = msg[-1].removeprefix("crmgen: ") if msg else "no output"
        raise BuildError(f"crmgen codegen {design} failed: {last}")
