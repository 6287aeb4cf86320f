"""The batch C step: batch.c.j2 rendered for a generated design, compiled with the generated code, the C
runtime and the plant's kernel into one shared library, loaded with cffi (ABI mode).

Built into ``<gen>/../cbatch-<hash>/`` (under build/, never the repository) once per content hash; a file lock
makes concurrent first uses by campaign workers build it once. The controllers are compiled with the SIL's
flags (sil/build.py) and the plant kernel with the plant's (sil/plant/kernel.py), so a vehicle gives the
numbers of the SIL's flight code and of Plant(backend="c").
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import cffi
import numpy as np

from generator import cdecl, contract, resources
from generator.errors import CrmgenError

HERE = resources.package_folder("sil", "campaign")
TEMPLATE = HERE / "batch.c.j2"

HEADER = HERE / "batch.h"
# The interface of batch.c, read from batch.h (generator/cdecl.py): cb_run_t, the functions, and the codes and
# record columns (CB_* enumeration constants) that sim.py reads back.
CDEF = cdecl.cdef(HEADER)
CODES = cdecl.enums(HEADER, "CB_")

_ffi = cffi.FFI()
_ffi.cdef(CDEF)
_LOADED: dict[str, Any] = {}


class BatchBuildError(CrmgenError, RuntimeError):
    """The batch library could not be built (no manifest, no compiler, a compiler error)."""


def _render(manifest: dict, where: str) -> tuple[str, list[dict]]:
    from sil.build import COMMANDS, FCU_DIR, SIGNALS, adapter_blocks, axes_ir, template_env
    from sil.plant import sixdof

    env = template_env(HERE, FCU_DIR)
    axes = axes_ir(manifest, where)
    ia = {n: i for i, n in enumerate(sixdof.AUX)}
    # cb_run's true value of each FCU signal, from the state x and the plant's auxiliary outputs aux
    truth = {"p": "x[9]", "q": "x[10]", "r": "x[11]", "phi": "py_mod(x[6] + pi, 2.0 * pi) - pi", "theta": "x[7]",
             "psi": "py_mod(x[8] + pi, 2.0 * pi) - pi", "ax": f"aux[{ia['fx']}]", "ay": f"aux[{ia['fy']}]",
             "az": f"aux[{ia['fz']}]", "alpha": f"aux[{ia['alpha']}]", "beta": f"aux[{ia['beta']}]",
             "mach": f"aux[{ia['mach']}]"}
    if set(truth) != set(SIGNALS):
        raise BatchBuildError(f"sil.build.SIGNALS ({', '.join(SIGNALS)}) and the true signals of cb_run "
                              f"({', '.join(truth)}) differ: update {Path(__file__).name}")
    numeric = contract.parse(manifest, where).numeric
    blocks = adapter_blocks(env, axes, numeric, 8, ctl="w->ctl_", y_trim="yt_all", u_trim="ut_all",
                            z_trim="w->z_trim", refused="refused[i]", sig="sig", cmd="cmd", adapt="adapt[i]",
                            u_deg="u_deg", record="batch_record.j2")
    text = env.get_template(TEMPLATE.name).render(
        axes=axes, n_axes=len(axes), numeric=numeric, n_sig=len(SIGNALS), n_cmd=len(COMMANDS), **blocks,
        nstate=sixdof.NSTATE, nparam=sixdof.NPARAM, naux=sixdof.NAUX, truth=[truth[n] for n in SIGNALS],
        phi=SIGNALS.index("phi"), q=SIGNALS.index("q"), alpha=SIGNALS.index("alpha"), beta=SIGNALS.index("beta"))
    return text, axes


class BatchLib:
    """The loaded library and the axes it steps (in manifest order)."""

    def __init__(self, path: Path, axes: list[dict], manifest: dict):
        key = str(path)
        if key not in _LOADED:
            _LOADED[key] = _ffi.dlopen(key)
        self.lib = _LOADED[key]
        self.ffi = _ffi
        self.path = path
        self.axes = [a["name"] for a in axes]
        self.manifest = manifest
        self.vehicle_size = int(self.lib.cb_sizeof_vehicle())

    def vehicles(self, n: int):
        """(buffer, pointer): zeroed memory for ``n`` vehicles and the ``cb_vehicle_t *`` into it (keep the
        buffer alive while the pointer is used)."""
        buf = _ffi.new("char[]", self.vehicle_size * n)
        return buf, _ffi.cast("cb_vehicle_t *", buf)

    def ptr(self, a: np.ndarray, ctype: str):
        if not a.flags.c_contiguous:
            raise ValueError("batch arrays must be C-contiguous")
        return _ffi.from_buffer(ctype + "[]", a)


def build(gen: str | Path, cc: str = "gcc") -> BatchLib:
    """Build (or reuse) the batch library for the flight code generated in ``gen``.

    Raises
    ------
    BatchBuildError
        Missing manifest or generated C, unusable manifest, no compiler, compiler error.
    """
    from sil.build import CFLAGS, load_manifest, run_tool
    from sil.plant import kernel

    run = functools.partial(run_tool, error=BatchBuildError)
    gen = Path(gen).resolve()
    mpath = gen / "manifest.json"
    manifest = load_manifest(gen, error=BatchBuildError)
    try:
        text, axes = _render(manifest, str(mpath))
    except CrmgenError as exc:
        raise BatchBuildError(str(exc)) from None
    # the C sources the manifest lists (the generated modules and the back-end's runtime), not every .c there
    c_gen = [gen / f for f in contract.parse(manifest, str(mpath)).sources]
    if not c_gen:
        raise BatchBuildError(f"{gen}: no generated C files")
    ksrc = kernel.source()
    h = hashlib.sha256()
    for part in (text, HEADER.read_text(), kernel.HEADER.read_text(), ksrc, json.dumps([cc, CFLAGS, kernel.CFLAGS])):
        h.update(part.encode())
    for p in [*c_gen, *sorted(gen.glob("*.h"))]:      # (an extra header is only hashed, never compiled)
        h.update(p.name.encode())
        h.update(p.read_bytes())
    digest = h.hexdigest()[:16]
    out = gen.parent / f"cbatch-{gen.name}-{digest}"
    lib = out / "libcbatch.so"
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(gen.parent / f".cbatch-{gen.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not lib.exists():
            if shutil.which(cc) is None:
                raise BatchBuildError(f"{cc}: compiler not found (run `make setup-sil`)")
            with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
                t = Path(tmp)
                (t / "batch.c").write_text(text)
                (t / "plant_kernel.c").write_text(ksrc)
                objs = []
                for src in [t / "batch.c", *c_gen]:
                    obj = t / (src.stem + ".o")
                    run([cc, *CFLAGS, "-fPIC", "-I", str(HERE), "-I", str(kernel.HERE), "-I", str(gen), "-c", str(src),
                         "-o", str(obj)], f"gcc {src.name}")
                    objs.append(obj)
                kobj = t / "plant_kernel.o"
                run([cc, *kernel.CFLAGS, "-fPIC", "-Dghv_step=cbk_ghv_step", "-Dghv_derivative=cbk_ghv_derivative",
                     "-I", str(kernel.HERE), "-c", str(t / "plant_kernel.c"), "-o", str(kobj)], "gcc plant kernel")
                run([cc, "-shared", *map(str, objs), str(kobj), "-lm", "-o", str(t / "libcbatch.so")],
                    "gcc (libcbatch.so)")
                tmp_out = t / "out"
                tmp_out.mkdir()
                shutil.move(str(t / "libcbatch.so"), str(tmp_out / "libcbatch.so"))
                (tmp_out / "batch.c").write_text(text)
                if out.exists():
                    shutil.rmtree(out)
                os.replace(tmp_out, out)
    return BatchLib(lib, axes, manifest)
