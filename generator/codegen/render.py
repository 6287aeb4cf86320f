"""Render the IR with Jinja2 into the generated files. The (template, output) pairs are listed here."""

from __future__ import annotations

import hashlib
import json
import os
import re
import tempfile
from pathlib import Path

import jinja2

from . import backends, emit_c

from .. import resources

TEMPLATES = resources.folder("templates")
RUNTIME = resources.folder("c_runtime")
# The runtime files codegen copies beside the generated modules, per back-end (its ``runtime_files``): the
# common header and the back-end's own part, nothing of another's. A fixed-point image then holds no float code
# whether or not the firmware links with --gc-sections. The manifest lists them; consumers read that list.
RUNTIME_FILES = backends.view("runtime_files")


def runtime_sources(numeric: str) -> list[str]:
    """The runtime's C sources of a back-end, by name: what a build compiles beside the generated modules."""
    return backends.get(numeric).runtime_sources()


def runtime_macros(*prefixes: str) -> dict[str, int]:
    """The integer-literal macros of c_runtime/crm_runtime.h whose names start with one of ``prefixes``
    (``#define NAME 0x0002u`` or ``(-2)``), read from its text: generating code needs no C compiler.
    tests/test_cdecl.py holds these values equal to the compiler's."""
    text = (RUNTIME / "crm_runtime.h").read_text()
    return {name: int(value, 0) for name, value in
            re.findall(r"^#define (\w+)\s+\(?(-?(?:0[xX][0-9A-Fa-f]+|\d+))[uU]?\)?(?=\s|$)", text, re.M)
            if name.startswith(prefixes)}


# The runtime ABI the generated code is checked against at compile time: the runtime header's own number.
RUNTIME_ABI = runtime_macros("CRM_RUNTIME_ABI")["CRM_RUNTIME_ABI"]


def pairs(ir: dict) -> list[tuple[str, str]]:
    """(template, output file) of one axis, in emission order."""
    return [("controller.h.j2", f"{ir['prefix']}.h"),
            (backends.get(ir["numeric"]).source_template, f"{ir['prefix']}.c")]


def environment(backend: backends.Backend | None = None) -> jinja2.Environment:
    """The templates of ``backend`` (its own folder first, then templates/; None: the default back-end's)."""
    backend = backend or backends.default()
    return jinja2.Environment(loader=jinja2.FileSystemLoader([str(d) for d in backend.template_dirs()]),
                              undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
                              keep_trailing_newline=True, autoescape=False)


def render_axis(ir: dict, env: jinja2.Environment | None = None) -> dict[str, tuple[str, str]]:
    """{output file: (template, text)} for one axis: the emit stage prints the IR as C, the templates place it."""
    backend = backends.get(ir["numeric"])
    env = env or environment(backend)
    ctx = emit_c.context(ir)
    ctx.update(runtime_abi=RUNTIME_ABI, backend_header=backend.header_partial, runtime_header=backend.runtime_header)
    return {out: (tpl, env.get_template(tpl).render(**ctx)) for tpl, out in pairs(ir)}


def sha256_text(text: str | bytes) -> str:
    data = text.encode() if isinstance(text, str) else text
    return hashlib.sha256(data).hexdigest()


RECORD_FILE = "design.record.json"


def _remove_stale(outdir: Path, keep: set[str]) -> None:
    """Remove what an earlier codegen into ``outdir`` wrote (the files its manifest lists) and this one does not
    write: a folder regenerated for another design, back-end or runtime layout holds no leftover a build could
    pick up. Nothing the manifest does not list is touched."""
    old = outdir / "manifest.json"
    try:
        listed = [f["path"] for f in json.loads(old.read_text(encoding="utf-8")).get("files", [])]
    except (OSError, ValueError, AttributeError, TypeError, KeyError):
        return
    for name in listed:
        p = outdir / name
        if name not in keep and isinstance(name, str) and p.parent == outdir and p.is_file():
            p.unlink()


def _put(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` unless it already holds exactly these bytes (its time stamp kept, so a build
    rebuilds nothing); a changed file is replaced whole (a temporary file renamed over it), so a build or a
    second codegen reading the folder meanwhile never sees a part-written file."""
    try:
        if path.read_bytes() == data:
            return
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_outputs(outdir: Path, files: dict[str, tuple[str, str]], manifest: dict,
                  record_text: str | None = None) -> list[str]:
    """Write the generated files, a byte copy of the back-end's runtime files, the design record the code was
    made from (``record_text``, as RECORD_FILE: the numbers every consumer's model of this code must use) and
    manifest.json; returns the file names."""
    backend = backends.get(manifest["numeric"])
    outdir.mkdir(parents=True, exist_ok=True)
    _remove_stale(outdir, set(files) | set(backend.runtime_files) | {RECORD_FILE})
    entries = []
    for name in sorted(files):
        tpl, text = files[name]
        _put(outdir / name, text.encode("utf-8"))
        entries.append({"path": name, "template": backend.template_origin(tpl), "sha256": sha256_text(text)})
    if record_text is not None:
        _put(outdir / RECORD_FILE, record_text.encode("utf-8"))
        entries.append({"path": RECORD_FILE, "template": "design record (crmgen record)",
                        "sha256": sha256_text(record_text)})
    for name in backend.runtime_files:
        data = backend.runtime_path(name).read_bytes()
        _put(outdir / name, data)
        entries.append({"path": name, "template": backend.runtime_origin(name), "sha256": sha256_text(data)})
    manifest = dict(manifest)
    manifest["files"] = entries
    _put(outdir / "manifest.json", (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode("utf-8"))
    return [e["path"] for e in entries] + ["manifest.json"]
