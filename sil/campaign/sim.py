"""Flying the cases of a campaign, without the bus stack: the flight code stepped on the plant's sensors.

Per 400 Hz tick k (t = k T), for every vehicle, what the SIL flight core does (sil/flight.py) minus the codecs:

1. the set-point due at t (scenario) is taken;
2. the true state is checked against the scenario's envelope (non-finite, |alpha|, |beta|): outside, the
   flight ends at t;
3. the sensors are read (truth delayed by whole samples, plus bias, plus seeded noise: sil.plant.SensorModel)
   and converted to float32; both axes step once (the FCU's adapter, batch.c.j2);
4. the plant integrates to t + T holding the commands (5 RK4 steps of the plant kernel); a vehicle that leaves
   the model is lost at t + T.

``fly_batch`` does this for many vehicles per process (GHV plants; the flights of other plants, JSBSim's, go one
at a time through ``fly_one``): the batch C step (batch.c.j2, ``cb_run``) runs the
whole tick loop of every vehicle (sensors, record, envelope, N flight computers, N plant kernels) for a chunk
of ticks per call; Python draws the sensor noise per chunk from each case's seeded generator.
``fly_single`` does it for one case with the plant's own public API (Plant, SensorModel) and numpy for the
record, one Python call per tick: the reference the batch is tested against. Both give the same numbers, bit
for bit. Each case is trimmed on its own (trim.trim), so that its result does not depend on its batch. The FCU
works about the trim the scenario says ("plant": the trim of the vehicle flown, as the SIL scenarios;
"nominal": the nominal vehicle's).

What it records per flight (METRICS): lost and why (the flight core's words), the end time, the roll-tracking RMS
error over the flight (true phi against the command, deg: the 45 deg step included), the mean |error| over the
last second (kept flights), peaks of |q|, |alpha - alpha_trim|, |beta| and surface deflection, the fractions of
ticks with any surface and with the elevator on its stop, ||Theta|| per axis and the flight code's input-fault
counts at the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from sil.flight import Hook

from .config import Campaign
from .dispersions import Case, cases as make_cases

RAD = math.pi / 180.0
#: Result fields of one flight (a case flown with one controller), in column order.
METRICS = ("lost", "reason", "t_end_s", "phi_rmse_deg", "phi_err_final_deg", "max_abs_q_deg_s",
           "max_abs_alpha_dev_deg", "max_abs_beta_deg", "max_abs_surface_deg", "surface_limit_frac",
           "elevator_limit_frac",
           "theta_norm_lon", "theta_norm_lat", "faults_lon", "faults_lat")
#: Reason of a vehicle that left the model (the plant's VehicleLost); its time is t_end_s.
LOST_MODEL = "vehicle lost: state left the model (|theta| > 89 deg, outside the atmosphere, or non-finite)"
#: Window at the end of the flight over which the final roll error is averaged, s.
FINAL_WINDOW_S = 1.0


@dataclass(frozen=True)
class Flight:
    """What every task of a campaign needs besides its case indices (picklable: sent to workers)."""

    campaign: Campaign
    gen: str            # directory of the generated flight code (shared filesystem on a cluster)


def _scenario(campaign: Campaign):
    from sil.scenario import load

    return load(campaign.scenario_path)


def _signals(x: np.ndarray, aux: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """True FCU signals (sil.build.SIGNALS order) of vehicles x (V, 18), aux (V, NAUX): (V, 12) float64.
    phi and psi are wrapped to [-pi, pi) as sensors.channels does (numpy's remainder is Python's float %)."""
    if out is None:
        out = np.empty((x.shape[0], 12))
    out[:, 0:3] = x[:, 9:12]
    np.remainder(x[:, 6] + np.pi, 2.0 * np.pi, out=out[:, 3])
    out[:, 3] -= np.pi
    out[:, 4] = x[:, 7]
    np.remainder(x[:, 8] + np.pi, 2.0 * np.pi, out=out[:, 5])
    out[:, 5] -= np.pi
    out[:, 6:9] = aux[:, _IA_F]
    out[:, 9:12] = aux[:, _IA_AIR]
    return out


def _aux_index():
    from sil.plant.sixdof import AUX

    ia = {n: i for i, n in enumerate(AUX)}
    return [ia["fx"], ia["fy"], ia["fz"]], [ia["alpha"], ia["beta"], ia["mach"]]


_IA_F, _IA_AIR = _aux_index()


def _sig_dict_to_row(s: dict) -> np.ndarray:
    from sil.build import SIGNALS

    return np.array([s[n] for n in SIGNALS], dtype=float)


class _Record:
    """Per-vehicle accumulators of the result fields."""

    def __init__(self, n: int, T: float, duration: float, n_axes: int):
        self.sq = np.zeros(n)
        self.count = np.zeros(n, dtype=np.int64)
        self.fin = np.zeros(n)
        self.fin_count = np.zeros(n, dtype=np.int64)
        self.q = np.zeros(n)
        self.alpha = np.zeros(n)
        self.beta = np.zeros(n)
        self.surf = np.zeros(n)
        self.at_limit = np.zeros(n, dtype=np.int64)
        self.elev_limit = np.zeros(n, dtype=np.int64)
        self.k_final = int(math.ceil((duration - FINAL_WINDOW_S) / T - 1e-9))
        self.theta = np.zeros((n, n_axes), dtype=np.float32)
        self.faults = np.zeros((n, n_axes), dtype=np.uint32)

    def sample(self, k: int, active: np.ndarray, x: np.ndarray, truth: np.ndarray, phi_cmd: float,
               alpha0: np.ndarray, limit: float) -> None:
        """Take tick k's true sample of the active vehicles."""
        with np.errstate(invalid="ignore"):
            e = (phi_cmd - truth[:, 3]) / RAD
            q = np.abs(truth[:, 1]) / RAD
            al = np.abs(truth[:, 9] - alpha0) / RAD
            be = np.abs(truth[:, 10]) / RAD
            pos = np.max(np.abs(x[:, 12:15]), axis=1)
            e = np.where(active, e, 0.0)
            q = np.where(active, q, self.q)
            al = np.where(active, al, self.alpha)
            be = np.where(active, be, self.beta)
            pos = np.where(active, pos, self.surf)
            self.sq += e * e
            self.count += active
            if k >= self.k_final:
                self.fin += np.abs(e)
                self.fin_count += active
            np.maximum(self.q, q, out=self.q)
            np.maximum(self.alpha, al, out=self.alpha)
            np.maximum(self.beta, be, out=self.beta)
            np.maximum(self.surf, pos, out=self.surf)
            self.at_limit += active & (pos >= limit - 1e-9)
            self.elev_limit += active & (np.abs(x[:, 12]) >= limit - 1e-9)


def _diverged(scenario, x: np.ndarray, truth: np.ndarray) -> list[str]:
    """The flight core's envelope (sil/flight.py _diverged) for every vehicle: '' inside, else the reason."""
    out = []
    finite = np.all(np.isfinite(x), axis=1)
    a = np.abs(truth[:, 9]) / RAD
    b = np.abs(truth[:, 10]) / RAD
    for i in range(x.shape[0]):
        if not finite[i]:
            out.append("non-finite plant state")
        elif not (a[i] <= scenario.abs_alpha_deg):
            out.append(f"|alpha| = {a[i]:.2f} deg beyond the envelope {scenario.abs_alpha_deg:g} deg")
        elif not (b[i] <= scenario.abs_beta_deg):
            out.append(f"|beta| = {b[i]:.2f} deg beyond the envelope {scenario.abs_beta_deg:g} deg")
        else:
            out.append("")
    return out


def _trims(cases: list[Case], scenario, mach: float, alt: float):
    """Trim of every case (trim.trim, one by one: a case's trim must not depend on its batch), or the error."""
    from sil.plant import TrimError, trim

    out: list = []                          # a trim point, or why the case has none
    for c in cases:
        try:
            out.append(trim(c.plant_config(scenario.cl_scale_controls), mach, alt))
        except TrimError as exc:
            out.append(str(exc))
    return out


def _fcu_trim(tp, scenario, mach: float, alt: float, cache: dict):
    """(u_trim_deg (3,), y_trim (12,)) the FCU works about, as the SIL runner sets them: the trim of the
    vehicle flown and its true sensors there ("plant"), or the nominal vehicle's ("nominal")."""
    from sil.plant import Plant, PlantConfig

    if scenario.trim == "nominal":
        if "nominal" not in cache:
            p = Plant(PlantConfig(), backend="c")
            cache["nominal"] = (p.trim(mach, alt).commands_deg, _sig_dict_to_row(p.sensors()))
        return cache["nominal"]
    from sil.plant import kernel
    from sil.plant.sixdof import NAUX

    aux = np.zeros(NAUX)
    kernel.load().derivative(np.ascontiguousarray(tp.state), np.ascontiguousarray(tp.commands_deg),
                             np.ascontiguousarray(tp.params), aux)
    return tp.commands_deg, _signals(tp.state[None, :], aux[None, :])[0]


def _lost_row(reason: str) -> dict:
    row: dict = {m: math.nan for m in METRICS}
    row.update(lost=True, reason=reason, t_end_s=0.0, faults_lon=0, faults_lat=0)
    return row


def fly_batch(flight: Flight, indices: list[int]) -> list[dict]:
    """Fly cases ``indices`` with every controller of the campaign, all vehicles stepped together.

    Returns one row per (case, controller), in case order then controller order: case index, seed,
    controller, the case's values and METRICS.
    """
    from sil.build import period_us
    from sil.flight import condition

    from . import cbatch

    camp = flight.campaign
    scenario = _scenario(camp)
    lib = cbatch.build(flight.gen)
    manifest = lib.manifest
    mach, alt = condition(scenario, manifest)
    T = period_us(manifest) * 1e-6
    duration = scenario.duration_s if camp.duration_s is None else camp.duration_s
    n_ticks = int(round(duration / T))
    cases = make_cases(camp, indices)
    from sil.plantspec import decide, of_manifest

    if decide(scenario, *of_manifest(manifest)).model != "ghv":
        # no batch kernel for this plant: each flight through the flight core, one at a time (fly_one)
        return [{"case": c.index, "seed": c.seed, "controller": name, **c.values,
                 **fly_one(lib, scenario, c, name, n_ticks, duration)} for c in cases for name in camp.controllers]
    trims = _trims(cases, scenario, mach, alt)
    ctl = camp.controllers
    flown = [(c, tp) for c, tp in zip(cases, trims) if not isinstance(tp, str)]
    results: dict[tuple[int, str], dict] = {}
    for c, tp in zip(cases, trims):
        if isinstance(tp, str):
            for name in ctl:
                results[(c.index, name)] = _lost_row(f"no trim: {tp}")
    if flown:
        _fly(lib, scenario, flown, ctl, mach, alt, T, n_ticks, duration, results)
    rows = []
    for c in cases:
        for name in ctl:
            rows.append({"case": c.index, "seed": c.seed, "controller": name, **c.values, **results[(c.index, name)]})
    return rows


def _fly(lib, scenario, flown, ctl, mach, alt, T, n_ticks, duration, results) -> None:
    """Every (case, controller) of ``flown`` as one vehicle of the batch; cb_run steps them a chunk of ticks
    per call. Vehicle j = case j // len(ctl), controller j % len(ctl)."""
    b = _batch_inputs(flown, ctl, scenario, mach, alt, T)
    out = _run_batch(lib, b, scenario, T, n_ticks, duration)
    _batch_rows(lib, flown, ctl, scenario, T, n_ticks, out, results)


@dataclass
class _BatchInputs:
    """The per-vehicle arrays the batch step reads (row j: vehicle j) and the sensor noise's streams."""

    x: np.ndarray             # plant state
    P: np.ndarray             # plant parameters
    u: np.ndarray             # surface commands at trim, deg
    y_trim: np.ndarray        # the FCU's trims (float32)
    u_trim: np.ndarray
    adapt: np.ndarray         # 1: the adaptive controller
    alpha0: np.ndarray        # trim angle of attack, rad
    delay: np.ndarray         # sensor delay, whole samples
    bias: np.ndarray          # sensor bias per signal
    sigma: np.ndarray         # sensor noise per signal
    gens: list                # one seeded generator per case
    noise_names: list[str]    # the noisy channels, in the sensor model's order (sorted names)
    bias_on: np.ndarray       # per signal: some case has a bias on it
    noise_on: np.ndarray      # per signal: noisy

    @property
    def noise_columns(self) -> list[tuple[int, int]]:
        """(draw column, signal index) of every noisy channel the FCU reads: one draw per noisy channel and
        read, in the sensor model's order; draws of channels the FCU does not read are taken from the same
        stream and dropped."""
        from sil.build import SIGNALS

        return [(i, SIGNALS.index(n)) for i, n in enumerate(self.noise_names) if n in SIGNALS]


def _batch_inputs(flown, ctl, scenario, mach, alt, T) -> _BatchInputs:
    from sil.build import SIGNALS
    from sil.plant import SensorModel
    from sil.plant.sixdof import NPARAM, NSTATE

    n_c = len(ctl)
    V = len(flown) * n_c
    NS = len(SIGNALS)
    cache: dict = {}
    b = _BatchInputs(x=np.zeros((V, NSTATE)), P=np.zeros((V, NPARAM)), u=np.zeros((V, 3)),
                     y_trim=np.zeros((V, NS), dtype=np.float32), u_trim=np.zeros((V, 3), dtype=np.float32),
                     adapt=np.zeros(V, dtype=np.uint8), alpha0=np.zeros(V), delay=np.zeros(V, dtype=np.int32),
                     bias=np.zeros((V, NS)), sigma=np.zeros((V, NS)), gens=[], noise_names=[],
                     bias_on=np.zeros(NS, dtype=np.uint8), noise_on=np.zeros(NS, dtype=np.uint8))
    bias_names: set[str] = set()
    for ci, (c, tp) in enumerate(flown):
        ut, yt = _fcu_trim(tp, scenario, mach, alt, cache)
        x0 = c.initial_state(tp.state)
        err = c.sensor_errors()
        d = SensorModel(err, rate_hz=1.0 / T).delay_samples      # the sensor model's own rounding of the delay
        b.noise_names = sorted(err.noise)                        # the same channels in every case of a campaign
        bias_names |= set(err.bias)
        b.gens.append(np.random.default_rng(err.seed))
        for k, name in enumerate(ctl):
            j = ci * n_c + k
            b.x[j], b.P[j], b.u[j] = x0, tp.params, tp.commands_deg
            b.y_trim[j], b.u_trim[j] = yt, ut
            b.adapt[j] = 1 if name == "adaptive" else 0
            b.alpha0[j] = tp.alpha_rad
            b.delay[j] = d
            for n, v in err.bias.items():
                if n in SIGNALS:
                    b.bias[j, SIGNALS.index(n)] = v
            for n, v in err.noise.items():
                if n in SIGNALS:
                    b.sigma[j, SIGNALS.index(n)] = v
    b.bias_on = np.array([n in bias_names for n in SIGNALS], dtype=np.uint8)
    b.noise_on = np.array([n in b.noise_names for n in SIGNALS], dtype=np.uint8)
    return b


def _setpoints_per_tick(scenario, T: float, n_ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """The set-point of every tick (phi, q; rad, rad/s), as the flight core takes them (due at t_s <= t + 1e-12)."""
    phi_cmd = np.zeros(n_ticks + 1)
    q_cmd = np.zeros(n_ticks + 1)
    cur = (0.0, 0.0)
    sps, nxt = list(scenario.setpoints), 0
    for k in range(n_ticks + 1):
        while nxt < len(sps) and sps[nxt].t_s <= k * T + 1e-12:
            cur = (sps[nxt].phi_deg * RAD, sps[nxt].q_deg_s * RAD)
            nxt += 1
        phi_cmd[k], q_cmd[k] = cur
    return phi_cmd, q_cmd


@dataclass
class _BatchOutputs:
    """What cb_run leaves per vehicle: the trim refusals, how and when a flight ended, the accumulated
    metrics and counts, ||Theta|| and the input-fault counts per axis."""

    refused: np.ndarray
    ended_k: np.ndarray
    code: np.ndarray
    code_value: np.ndarray
    acc: np.ndarray
    cnt: np.ndarray
    theta: np.ndarray
    faults: np.ndarray


def _run_batch(lib, b: _BatchInputs, scenario, T, n_ticks, duration) -> _BatchOutputs:
    """Initialise every vehicle's flight computers and fly the batch, a chunk of ticks per cb_run call, until
    the end or until no vehicle flies."""
    from sil.build import SIGNALS
    from sil.plant import PlantConfig
    from sil.plant.sixdof import NAUX
    from .cbatch import CODES as CB

    ffi, C, ptr = lib.ffi, lib.lib, lib.ptr
    V, NS = b.x.shape[0], len(SIGNALS)
    n_c = V // len(b.gens)
    n_axes = len(lib.axes)
    cols = b.noise_columns
    veh_mem, veh = lib.vehicles(V)
    o = _BatchOutputs(refused=np.zeros(V, dtype=np.uint8), ended_k=np.full(V, -1, dtype=np.int32),
                      code=np.zeros(V, dtype=np.int32), code_value=np.zeros(V),
                      acc=np.zeros((V, CB["CB_N_ACC"])), cnt=np.zeros((V, CB["CB_N_CNT"]), dtype=np.int64),
                      theta=np.zeros((V, n_axes), dtype=np.float32), faults=np.zeros((V, n_axes), dtype=np.uint32))
    C.cb_init(veh, V, ptr(b.y_trim, "float"), ptr(b.u_trim, "float"), ptr(o.refused, "uint8_t"))
    aux = np.zeros((V, NAUX))
    C.cb_plant_aux(V, ptr(b.x, "double"), ptr(b.u, "double"), ptr(b.P, "double"), ptr(aux, "double"))
    dmax = int(b.delay.max())
    hist = np.zeros((V, dmax + 1, NS))
    state = np.zeros(V, dtype=np.uint8)
    state[o.refused != 0] = CB["CB_ENDED"]                       # before the first tick: not flown
    dt_plant = PlantConfig().dt_s
    substeps = int(round(T / dt_plant))
    if not math.isclose(substeps * dt_plant, T, rel_tol=1e-9):
        raise ValueError(f"flight-code period {T:g} s is not a whole number of plant steps {dt_plant:g} s")
    phi_cmd, q_cmd = _setpoints_per_tick(scenario, T, n_ticks)
    k_final = int(math.ceil((duration - FINAL_WINDOW_S) / T - 1e-9))
    limit = float(PlantConfig().actuators.pos_max_deg)
    chunk = 400
    keep = [veh_mem, b, aux, hist, state, o]                     # buffers the C side points into
    for k0 in range(0, n_ticks + 1, chunk):
        k1 = min(k0 + chunk, n_ticks + 1)
        z = np.zeros((V, k1 - k0, NS))
        if cols:
            for ci, g in enumerate(b.gens):
                draws = g.standard_normal((k1 - k0, len(b.noise_names)))
                for col, si in cols:
                    z[ci * n_c:(ci + 1) * n_c, :, si] = draws[:, col]
        pc, qc = np.ascontiguousarray(phi_cmd[k0:k1]), np.ascontiguousarray(q_cmd[k0:k1])
        run = ffi.new("cb_run_t *", dict(
            n=V, n_ticks=n_ticks, k0=k0, k1=k1, substeps=substeps, dmax=dmax, k_final=k_final,
            dt_plant_s=dt_plant, rad=RAD, env_alpha_deg=scenario.abs_alpha_deg, env_beta_deg=scenario.abs_beta_deg,
            limit_deg=limit, phi_cmd=ptr(pc, "double"), q_cmd=ptr(qc, "double"), bias_on=ptr(b.bias_on, "uint8_t"),
            noise_on=ptr(b.noise_on, "uint8_t")))
        C.cb_run(run, veh, ptr(b.x, "double"), ptr(b.u, "double"), ptr(b.P, "double"), ptr(aux, "double"),
                 ptr(hist, "double"), ptr(b.delay, "int32_t"), ptr(b.bias, "double"), ptr(b.sigma, "double"),
                 ptr(z, "double"), ptr(b.adapt, "uint8_t"), ptr(b.alpha0, "double"), ptr(state, "uint8_t"),
                 ptr(o.ended_k, "int32_t"), ptr(o.code, "int32_t"), ptr(o.code_value, "double"),
                 ptr(o.acc, "double"), ptr(o.cnt, "int64_t"), ptr(o.theta, "float"), ptr(o.faults, "uint32_t"))
        if not np.any(state == CB["CB_FLYING"]):
            break
    del keep
    return o


def _batch_rows(lib, flown, ctl, scenario, T, n_ticks, o: _BatchOutputs, results) -> None:
    """The result row of every (case, controller) of the batch, into ``results``."""
    from .cbatch import CODES as CB

    n_c = len(ctl)
    ax_idx = {name: i for i, name in enumerate(lib.axes)}
    for ci, (c, _) in enumerate(flown):
        for kk, name in enumerate(ctl):
            j = ci * n_c + kk
            if o.refused[j]:
                results[(c.index, name)] = _lost_row(_trim_refused(int(o.refused[j])))
                continue
            lost = bool(o.code[j] != CB["CB_END_NONE"])
            k_end = int(o.ended_k[j]) if lost else n_ticks
            a, c_ = o.acc[j], o.cnt[j]
            n = max(int(c_[CB["CB_CNT_N"]]), 1)
            fin = c_[CB["CB_CNT_FIN"]]
            row = {
                "lost": lost, "reason": _reason(int(o.code[j]), float(o.code_value[j]), scenario),
                "t_end_s": k_end * T,
                "phi_rmse_deg": math.sqrt(a[CB["CB_ACC_SQ"]] / n),
                "phi_err_final_deg": (a[CB["CB_ACC_FIN"]] / fin) if (not lost and fin) else math.nan,
                "max_abs_q_deg_s": a[CB["CB_ACC_Q"]], "max_abs_alpha_dev_deg": a[CB["CB_ACC_ALPHA"]],
                "max_abs_beta_deg": a[CB["CB_ACC_BETA"]], "max_abs_surface_deg": a[CB["CB_ACC_SURF"]],
                "surface_limit_frac": c_[CB["CB_CNT_LIMIT"]] / n, "elevator_limit_frac": c_[CB["CB_CNT_ELEV"]] / n,
                "theta_norm_lon": float(o.theta[j, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else math.nan,
                "theta_norm_lat": float(o.theta[j, ax_idx["lateral"]]) if "lateral" in ax_idx else math.nan,
                "faults_lon": int(o.faults[j, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else 0,
                "faults_lat": int(o.faults[j, ax_idx["lateral"]]) if "lateral" in ax_idx else 0,
            }
            results[(c.index, name)] = _plain(row)


def _trim_refused(n_axes: int) -> str:
    """Reason of a vehicle whose flight code refused the FCU's trim (fcu_axes_init): not flown, as the SIL's
    FCU would not fly it; counted with the untrimmable cases ("no trim")."""
    return (f"no trim: the flight code refused the FCU trim on {n_axes} axis/axes (outside its declared "
            "measurement or surface ranges)")


def _reason(code: int, value: float, scenario) -> str:
    """cb_run's end codes (CB_END_* of batch.h) as the flight core words them (sil/flight.py _diverged)."""
    from .cbatch import CODES as CB

    if code == CB["CB_END_NONE"]:
        return ""
    if code == CB["CB_END_NONFINITE"]:
        return "non-finite plant state"
    if code == CB["CB_END_ALPHA"]:
        return f"|alpha| = {value:.2f} deg beyond the envelope {scenario.abs_alpha_deg:g} deg"
    if code == CB["CB_END_BETA"]:
        return f"|beta| = {value:.2f} deg beyond the envelope {scenario.abs_beta_deg:g} deg"
    return LOST_MODEL


def _plain(row: dict) -> dict:
    """The METRICS of a row as plain Python values (bool, str, int, float), in order."""
    out = {}
    for m in METRICS:
        v = row[m]
        out[m] = v if isinstance(v, (bool, str)) else (int(v) if m.startswith("faults") else float(v))
    return out


class _RecordHook(Hook):
    """The campaign's record of one flight (_Record with one vehicle), as a flight-core hook: every sampled
    tick's truth (the one the flight ended at included), and the flight code's Theta norms and fault counts
    after each step."""

    def __init__(self, T: float, duration: float, n_axes: int, alpha0: float):
        self.rec = _Record(1, T, duration, n_axes)
        self.alpha0 = np.array([alpha0])
        self.active = np.array([True])

    def tick(self, ctx, tick) -> None:
        tr = tick.truth
        x = np.zeros((1, 15))
        x[0, 12:15] = tr.surface_deg
        truth = np.zeros((1, 12))
        truth[0, 1], truth[0, 3], truth[0, 9], truth[0, 10] = tr.q, tr.phi, tr.alpha, tr.beta
        self.rec.sample(tick.k, self.active, x, truth, tick.phi_cmd, self.alpha0, ctx.limits_deg[0])
        if tick.u is not None:
            self.rec.theta[:] = ctx.link.theta
            self.rec.faults[:] = ctx.link.faults


def fly_one(lib, scenario, case: Case, controller: str, n_ticks: int, duration: float) -> dict:
    """Fly ``case`` with one controller through the flight core in direct mode (sil/direct.py: the batch
    step with one vehicle, no bus), on the plant of the scenario's model; the METRICS of the flight."""
    from sil import flight as core
    from sil.build import period_us
    from sil.direct import TrimRefused
    from sil.plant import SensorModel, TrimError

    T = period_us(lib.manifest) * 1e-6
    mach, alt = core.condition(scenario, lib.manifest)
    plant = case.plant(scenario, lib.manifest)
    try:
        tp = plant.trim(mach, alt)
        ut, yt = core.fcu_trim(scenario, lib.manifest, plant, tp)
    except TrimError as exc:
        return _lost_row(f"no trim: {exc}")
    case.set_initial_state(plant)
    hook = _RecordHook(T, duration, len(lib.axes), tp.alpha_rad)
    sc = replace(scenario, adapt=(controller == "adaptive"))
    try:
        res = core.fly(sc, lib, Path("."), plant, ut, yt, mode="direct", n_ticks=n_ticks,
                       sensor_model=SensorModel(case.sensor_errors(), rate_hz=1.0 / T), hooks=(hook,))
    except TrimRefused as exc:
        return _lost_row(_trim_refused(exc.n_axes))
    rec = hook.rec
    ax_idx = {name: i for i, name in enumerate(lib.axes)}
    lost = res.diverged
    n = max(int(rec.count[0]), 1)
    row = {
        "lost": lost, "reason": LOST_MODEL if res.left_model else res.reason, "t_end_s": res.t_end_s,
        "phi_rmse_deg": math.sqrt(rec.sq[0] / n),
        "phi_err_final_deg": (rec.fin[0] / rec.fin_count[0]) if (not lost and rec.fin_count[0]) else math.nan,
        "max_abs_q_deg_s": rec.q[0], "max_abs_alpha_dev_deg": rec.alpha[0], "max_abs_beta_deg": rec.beta[0],
        "max_abs_surface_deg": rec.surf[0], "surface_limit_frac": rec.at_limit[0] / n,
        "elevator_limit_frac": rec.elev_limit[0] / n,
        "theta_norm_lon": float(rec.theta[0, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else math.nan,
        "theta_norm_lat": float(rec.theta[0, ax_idx["lateral"]]) if "lateral" in ax_idx else math.nan,
        "faults_lon": int(rec.faults[0, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else 0,
        "faults_lat": int(rec.faults[0, ax_idx["lateral"]]) if "lateral" in ax_idx else 0,
    }
    return _plain(row)


def fly_single(flight: Flight, index: int, seed: int | None = None) -> list[dict]:
    """Fly case ``index`` (or the case of ``seed``) with every controller, one flight at a time through the
    flight core (``fly_one``): the plant's public API, SensorModel for the sensor errors, the batch C step with
    N = 1. The reference ``fly_batch`` is checked against, and how campaigns fly plants without a batch kernel
    (JSBSim); rows as fly_batch."""
    from sil.build import period_us

    from . import cbatch

    camp = flight.campaign
    scenario = _scenario(camp)
    lib = cbatch.build(flight.gen)
    T = period_us(lib.manifest) * 1e-6
    duration = scenario.duration_s if camp.duration_s is None else camp.duration_s
    n_ticks = int(round(duration / T))
    if seed is None:
        (case,) = make_cases(camp, [index])
    else:
        from .dispersions import case_from_seed
        case = case_from_seed(camp, index, seed)
    return [{"case": case.index, "seed": case.seed, "controller": name, **case.values,
             **fly_one(lib, scenario, case, name, n_ticks, duration)} for name in camp.controllers]
