"""The in-process flight computer: ``libfcu.so`` loaded with cffi (ABI mode).

The declarations below repeat ``sil/fcu/fcu.h``; :class:`Fcu` checks at load time that every struct has the
size the C compiler gave it (``fcu_sizeof``), so a header change that is not carried here fails loudly.
One FCU per process: the C layer keeps its state in static memory, as firmware does.
"""

from __future__ import annotations

from pathlib import Path

import cffi

from .build import SIGNALS
# fcu_status_t.flags (sil/fcu/fcu.h FCU_FLAG_*, the dialect's CRM_STATUS_FLAGS)
FLAG_SENSOR_LOST, FLAG_SURF_ELEV, FLAG_SURF_AIL, FLAG_SURF_RUD, FLAG_SAMPLE_LATE, FLAG_TRIM_REFUSED = (
    0x01, 0x02, 0x04, 0x08, 0x10, 0x20)

CDEF = """
typedef struct {
    uint32_t steps, can_rx, can_tx, can_rejected, can_bad_id, can_bad_len, can_bad_crc, can_repeated,
             can_skipped, gcs_rx, gcs_tx, gcs_dropped, gcs_bad_setpoint, hil_rx, hil_tx, stale,
             faults_lon, faults_lat, can_tx_dropped, trim_refused, gcs_parse_errors, time_stale, time_gap,
             sample_missed, sample_late, sensor_lost, surf_fault_elev, surf_fault_ail, surf_fault_rud,
             gcs_bad_command, gcs_out_rx, gcs_out_tx, gcs_out_dropped, gcs_out_parse_errors,
             gcs_out_bad_setpoint, gcs_out_bad_command;
} fcu_counters_t;
typedef struct {
    float u_trim_deg[3];
    float y_trim[12];
    float surf_limit_deg[3];
    float phi_cmd_rad;
    float q_cmd_rad_s;
    uint8_t adapt;
    uint8_t servo_hil;
} fcu_config_t;
typedef struct {
    uint32_t n_axes;
    float theta_norm[4];
    float z_err[4];
    uint32_t faults[4];
} fcu_axes_telem_t;
typedef struct {
    uint64_t t_us;
    float sig[12];
    float u_cmd_deg[3];
    float surf_pos_deg[3];
    float phi_cmd_rad;
    float q_cmd_rad_s;
    uint8_t adapt;
    fcu_axes_telem_t axes;
    fcu_counters_t counters;
    uint32_t flags;
    uint64_t tick_us;
} fcu_status_t;
typedef struct {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
} fcu_can_frame_t;
int fcu_init(const fcu_config_t *cfg);
int fcu_can_rx(uint32_t id, const uint8_t *data, uint8_t len);
int fcu_can_tx(fcu_can_frame_t *f);
uint32_t fcu_gcs_rx(const uint8_t *buf, size_t len);
size_t fcu_gcs_tx(uint8_t *buf, size_t cap);
uint32_t fcu_gcs_link_rx(uint32_t link, const uint8_t *buf, size_t len);
size_t fcu_gcs_link_tx(uint32_t link, uint8_t *buf, size_t cap);
void fcu_gcs_link_enable(uint32_t link, int enabled);
int fcu_step_sample(uint64_t t_us, const float sig[12]);
void fcu_tick(uint64_t now_us);
size_t fcu_hil_status(uint8_t *buf, size_t cap);
void fcu_get_status(fcu_status_t *s);
void fcu_gcs_send_status(void);
size_t fcu_sizeof(int which);
uint8_t fcu_crc8(uint32_t id, const uint8_t *data);
const uint32_t fcu_axes_period_us;
const int fcu_axes_lon_index;
const int fcu_axes_lat_index;
"""

_ffi = cffi.FFI()
_ffi.cdef(CDEF)
_loaded: dict[str, object] = {}


class Fcu:
    """Thin wrapper of the C FCU: frames in, frames out, ground-link bytes in and out, status."""

    STEPPED = 1

    def __init__(self, lib_path: str | Path):
        path = str(Path(lib_path).resolve())
        if path not in _loaded:
            _loaded[path] = _ffi.dlopen(path)
        self.lib = _loaded[path]
        for which, name in enumerate(("fcu_status_t", "fcu_config_t", "fcu_can_frame_t")):
            c_size = self.lib.fcu_sizeof(which)
            if c_size != _ffi.sizeof(name):
                raise RuntimeError(f"{path}: {name} is {c_size} bytes in C, {_ffi.sizeof(name)} in sil/fcu_lib.py "
                                   "(fcu.h changed: update CDEF)")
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
