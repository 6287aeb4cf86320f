"""The in-process flight computer: ``libfcu.so`` loaded with cffi (ABI mode).

The declarations, the flags and the return codes are read from ``sil/fcu/fcu.h`` (generator/cdecl.py);
:class:`Fcu` checks at load time that every struct has the size the C compiler gave it (``fcu_sizeof``), so a
library built from another header fails loudly.
One FCU per process: the C layer keeps its state in static memory, as firmware does.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cffi

from generator import cdecl

from .build import FCU_DIR, SIGNALS

HEADER = FCU_DIR / "fcu.h"
# fcu_status_t.flags (FCU_FLAG_*, the dialect's CRM_STATUS_FLAGS) and fcu_can_rx's return values (FCU_RX_*)
FLAGS = cdecl.macros(HEADER, "FCU_FLAG_")
RX = cdecl.macros(HEADER, "FCU_RX_")
FLAG_SENSOR_LOST, FLAG_SURF_ELEV, FLAG_SURF_AIL, FLAG_SURF_RUD, FLAG_SAMPLE_LATE, FLAG_TRIM_REFUSED = (
    FLAGS[f"FCU_FLAG_{n}"] for n in ("SENSOR_LOST", "SURF_ELEV", "SURF_AIL", "SURF_RUD", "SAMPLE_LATE",
                                     "TRIM_REFUSED"))
CDEF = cdecl.cdef(HEADER)

_ffi = cffi.FFI()
_ffi.cdef(CDEF)
_loaded: dict[str, Any] = {}
# fcu_sizeof(which): FCU_SIZEOF_<TYPE> -> fcu_<type>_t
SIZED = {f"fcu_{k[len('FCU_SIZEOF_'):].lower()}_t": v for k, v in cdecl.enums(HEADER, "FCU_SIZEOF_").items()}


# fcu_counters_t's fields, in order; ground link 1's are the gcs_out_* ones
COUNTERS = tuple(k for k, _ in _ffi.typeof("fcu_counters_t").fields)
OUT_LINK = {k: "gcs_" + k[len("gcs_out_"):] for k in COUNTERS if k.startswith("gcs_out_")}


def fcu_counts(link0, link1=None) -> dict[str, int]:
    """Every FCU counter and the flags as ``fcu_<name>``, from CRM_STATUS-like records: ``link0`` carries
    ground link 0's gcs_* counters and all the others, ``link1`` (None: link 1 not served, its counters 0)
    ground link 1's as gcs_*. Attribute access (a CRM_STATUS message) or a mapping (Fcu.counters())."""
    get = (lambda r, k: r[k]) if isinstance(link0, dict) else getattr
    out = {f"fcu_{k}": int(get(link0, k)) for k in (*COUNTERS, "flags") if k not in OUT_LINK}
    for k, k_as in OUT_LINK.items():
        out[f"fcu_{k}"] = 0 if link1 is None else int(get(link1, k_as))
    return out


class Fcu:
    """Thin wrapper of the C FCU: frames in, frames out, ground-link bytes in and out, status."""

    STEPPED = RX["FCU_RX_STEPPED"]

    def __init__(self, lib_path: str | Path):
        path = str(Path(lib_path).resolve())
        if path not in _loaded:
            _loaded[path] = _ffi.dlopen(path)
        self.lib = _loaded[path]
        for name, which in SIZED.items():
            c_size = self.lib.fcu_sizeof(which)
            if c_size != _ffi.sizeof(name):
                raise RuntimeError(f"{path}: {name} is {c_size} bytes in C, {_ffi.sizeof(name)} as declared by "
                                   f"{HEADER}: the library was built from another fcu.h (rebuild it)")
        self._frame = _ffi.new("fcu_can_frame_t *")
        self._status = _ffi.new("fcu_status_t *")
        self._buf = _ffi.new("uint8_t[]", 512)
        self._data = _ffi.new("uint8_t[8]")

    def init(self, u_trim_deg, y_trim: dict[str, float], surf_limit_deg, phi_cmd_rad: float, q_cmd_rad_s: float,
             adapt: bool) -> None:
        cfg = _ffi.new("fcu_config_t *")
        cfg.u_trim_deg = list(map(float, u_trim_deg))
        cfg.y_trim = [float(y_trim.get(s, 0.0)) for s in SIGNALS]
        cfg.surf_limit_deg = list(map(float, surf_limit_deg))
        cfg.phi_cmd_rad = phi_cmd_rad
        cfg.q_cmd_rad_s = q_cmd_rad_s
        cfg.adapt = 1 if adapt else 0
        refused = self.lib.fcu_init(cfg)
        if refused:
            from generator.errors import CrmgenError
            raise CrmgenError(f"FCU: {refused} axis/axes refused the trim (u_trim {list(u_trim_deg)} deg, y_trim "
                              f"{y_trim}): outside the design's declared ranges")

    def can_rx(self, frame_id: int, data: bytes | bytearray) -> int:
        self._data[0:len(data)] = bytes(data)
        return self.lib.fcu_can_rx(frame_id, self._data, len(data))

    def can_tx(self):
        f = self._frame
        while self.lib.fcu_can_tx(f):
            yield f.id, bytes(_ffi.buffer(f.data, f.len))

    def gcs_rx(self, data: bytes, link: int = 0) -> int:
        """Bytes from ground link ``link`` (0: the SIL's ground station, 1: an outside one); messages parsed."""
        return self.lib.fcu_gcs_link_rx(link, data, len(data))

    def gcs_tx(self, link: int = 0):
        """The datagrams queued on ground link ``link``."""
        while (n := self.lib.fcu_gcs_link_tx(link, self._buf, 512)) > 0:
            yield bytes(_ffi.buffer(self._buf, n))

    def step_sample(self, sample_us: int, signals) -> None:
        """A sample handed straight to the FCU's sample path (fcu_step_sample; floats in SIGNALS order)."""
        self.lib.fcu_step_sample(sample_us, _ffi.new("float[]", [float(v) for v in signals]))

    def set_key(self, link: int, key: bytes | None, t0: int = 0) -> None:
        """MAVLink 2 signing on ground link ``link`` with the 32-byte ``key`` (None: off; fcu_init clears it);
        ``t0``: the signing time stamp of the FCU's time 0 (10 us units since 2015-01-01, fcu.h)."""
        if key is not None and len(key) != 32:
            raise ValueError(f"a signing key is 32 bytes, got {len(key)}")
        if self.lib.fcu_gcs_link_set_key(link, _ffi.NULL if key is None else bytes(key), int(t0)) != 0:
            raise ValueError(f"ground link {link}: the FCU has no such link")

    def gcs_link_enable(self, link: int, enabled: bool = True) -> None:
        """Serve ground link ``link`` (1: an outside ground station) from now on (fcu_init disables it)."""
        self.lib.fcu_gcs_link_enable(link, 1 if enabled else 0)

    def tick(self, now_us: int) -> None:
        """The scheduler's tick (fcu_tick): after the period's frames, with the time of the period."""
        self.lib.fcu_tick(now_us)

    def status(self):
        self.lib.fcu_get_status(self._status)
        return self._status

    def counters(self) -> dict[str, int]:
        c = self.status().counters
        return {k: int(getattr(c, k)) for k, _ in _ffi.typeof("fcu_counters_t").fields}
