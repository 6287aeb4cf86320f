"""Build and load the compiled single-vehicle kernel (kernel.c) through cffi.

The C source gets its indices and constants from the Python definitions (sixdof.PARAMS, atmosphere), and is
compiled once per content hash into the per-user cache (``plant-kernel/``, generator/resources.py: never the
installed package or the working directory). A file lock makes concurrent first uses (campaign workers) build
it once.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from . import atmosphere as atm
from . import sixdof
from .errors import PlantBuildError

from generator import resources

HERE = resources.package_folder("sil", "plant")
HEADER = HERE / "kernel.h"
CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off", "-fno-fast-math"]


def _arr(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def source() -> str:
    """The complete C source: the #defines from the Python model, then kernel.c."""
    defs = [f"#define NSTATE {sixdof.NSTATE}"]
    defs += [f"#define P_{name} {i}" for i, name in enumerate(sixdof.PARAMS)]
    consts = dict(ATM_FT=atm.FT, ATM_SLUG_FT3=atm.SLUG_FT3, ATM_R_EARTH=atm.R_EARTH_SI, ATM_G_M_R=atm.G_M_R,
                  ATM_R_AIR=atm.R_AIR, ATM_GAMMA=atm.GAMMA, ATM_ALT_MIN_FT=atm.ALT_MIN_FT,
                  ATM_ALT_MAX_FT=atm.ALT_MAX_FT, THETA_LOST_RAD=float(sixdof.THETA_LOST_RAD))
    defs += [f"#define {k} ({float(v)!r})" for k, v in consts.items()]
    defs += [f"#define ATM_N {len(atm.H_BASE)}", f"#define ATM_H_BASE {_arr(atm.H_BASE)}",
             f"#define ATM_T_BASE {_arr(atm.T_BASE)}", f"#define ATM_P_BASE {_arr(atm.P_BASE)}",
             f"#define ATM_LAPSE {_arr(atm.LAPSE)}"]
    return "\n".join(defs) + "\n" + (HERE / "kernel.c").read_text()


class Kernel:
    """The loaded kernel: ``lib`` (ghv_step and ghv_derivative, for pointers from ``ptr``) and ``derivative``
    on float64 numpy arrays (C-contiguous)."""

    def __init__(self, module):
        self.ffi = module.ffi
        self.lib = module.lib

    def ptr(self, a: np.ndarray):
        if a.dtype != np.float64 or not a.flags.c_contiguous:
            raise ValueError("kernel arrays must be C-contiguous float64")
        return self.ffi.from_buffer("double[]", a)

    def derivative(self, x: np.ndarray, u: np.ndarray, P: np.ndarray, aux: np.ndarray | None = None) -> np.ndarray:
        d = np.empty(sixdof.NSTATE)
        self.lib.ghv_derivative(self.ptr(x), self.ptr(u), self.ptr(P), self.ptr(d),
                                self.ffi.NULL if aux is None else self.ptr(aux))
        return d


_LOADED: Kernel | None = None


def load() -> Kernel:
    """The kernel, built on first use (gcc via cffi, about 1 s), then cached on disk and in the process."""
    global _LOADED
    if _LOADED is not None:
        return _LOADED
    src = source()
    digest = hashlib.sha256((src + HEADER.read_text() + " ".join(CFLAGS)).encode()).hexdigest()[:16]
    name = f"_ghv_kernel_{digest}"
    BUILD = resources.cache_dir("plant-kernel")
    with open(BUILD / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        found = sorted(BUILD.glob(f"{name}*.so"))
        if not found:
            import cffi

            from generator import cdecl
            ffi = cffi.FFI()
            ffi.cdef(cdecl.cdef(HEADER))
            ffi.set_source(name, src, extra_compile_args=CFLAGS, include_dirs=[str(HERE)], libraries=["m"])
            with tempfile.TemporaryDirectory(dir=BUILD) as tmp:
                try:
                    built = Path(ffi.compile(tmpdir=tmp, verbose=False))
                except Exception as exc:  # cffi raises distutils/setuptools errors of several kinds
                    raise PlantBuildError(f"cannot build the plant kernel {HERE / 'kernel.c'} "
                                          f"(Plant(backend='numpy') needs no compiler): {exc}") from exc
                target = BUILD / built.name
                shutil.move(str(built), str(target))
                os.chmod(target, 0o755)
            found = [target]
    spec = importlib.util.spec_from_file_location(name, found[0])
    if spec is None or spec.loader is None:
        raise ImportError(f"{found[0]}: not a loadable extension module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _LOADED = Kernel(module)
    return _LOADED
