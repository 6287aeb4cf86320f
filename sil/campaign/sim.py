"""Flying the cases of a campaign, without the bus stack: the flight code stepped on the plant's sensors.

Per 400 Hz tick k (t = k T), for every vehicle, what the SIL runner does (sil/runner.py) minus the codecs:

1. the set-point due at t (scenario) is taken;
2. the true state is checked against the scenario's envelope (non-finite, |alpha|, |beta|): outside, the
   flight ends at t;
3. the sensors are read (truth delayed by whole samples, plus bias, plus seeded noise: sil.plant.SensorModel)
   and converted to float32; both axes step once (the FCU's adapter, batch.c.j2);
4. the plant integrates to t + T holding the commands (5 RK4 steps of the plant kernel); a vehicle that leaves
   the model is lost at t + T.

``fly_batch`` does this for many vehicles per call (the batch C step: N flight computers and N plant kernels
in one call per tick, numpy for the sensors). ``fly_single`` does it for one case with the plant's own
public API (Plant, SensorModel), one Python call per tick: the reference the batch is tested against.
Both give the same numbers, bit for bit. The FCU works about the trim the scenario says ("plant": the trim
of the vehicle flown, as the SIL scenarios; "nominal": the nominal vehicle's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import Campaign
from .dispersions import Case, cases as make_cases

RAD = math.pi / 180.0
#: Result fields of one flight (a case flown with one controller), in column order.
METRICS = ("lost", "reason", "t_end_s", "phi_rmse_deg", "phi_err_final_deg", "max_abs_q_deg_s",
           "max_abs_alpha_dev_deg", "max_abs_beta_deg", "max_abs_surface_deg", "surface_limit_frac",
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


def _condition(manifest: dict) -> tuple[float, float]:
    import tomllib

    from generator.errors import DesignFileError

    path = manifest.get("design_file")
    try:
        with open(path, "rb") as fh:
            cond = tomllib.load(fh)["condition"]
        return float(cond["mach"]), float(cond["altitude_ft"])
    except (OSError, KeyError, TypeError, ValueError, tomllib.TOMLDecodeError) as exc:
        raise DesignFileError(f"{path}: condition.mach / condition.altitude_ft needed by the campaign ({exc})") \
            from None


def _period(manifest: dict) -> tuple[int, float]:
    rate = float(manifest["rate_hz"])
    us = int(round(1e6 / rate))
    return us, us * 1e-6


def _signals(x: np.ndarray, aux: np.ndarray) -> np.ndarray:
    """True FCU signals (sil.build.SIGNALS order) of vehicles x (V, 18), aux (V, NAUX): (V, 12) float64."""
    from sil.plant.sixdof import AUX

    ia = {n: i for i, n in enumerate(AUX)}
    wrap = lambda a: (a + np.pi) % (2.0 * np.pi) - np.pi  # noqa: E731  (sensors.channels: [-pi, pi))
    return np.stack([x[:, 9], x[:, 10], x[:, 11], wrap(x[:, 6]), x[:, 7], wrap(x[:, 8]),
                     aux[:, ia["fx"]], aux[:, ia["fy"]], aux[:, ia["fz"]], aux[:, ia["alpha"]],
                     aux[:, ia["beta"]], aux[:, ia["mach"]]], axis=1)


def _sig_dict_to_row(s: dict) -> np.ndarray:
    from sil.build import SIGNALS

    return np.array([s[n] for n in SIGNALS], dtype=float)


class _Record:
    """Per-vehicle accumulators of the result fields."""

    def __init__(self, n: int, n_ticks: int, T: float, duration: float, n_axes: int):
        self.sq = np.zeros(n)
        self.count = np.zeros(n, dtype=np.int64)
        self.fin = np.zeros(n)
        self.fin_count = np.zeros(n, dtype=np.int64)
        self.q = np.zeros(n)
        self.alpha = np.zeros(n)
        self.beta = np.zeros(n)
        self.surf = np.zeros(n)
        self.at_limit = np.zeros(n, dtype=np.int64)
        self.k_final = int(math.ceil((duration - FINAL_WINDOW_S) / T - 1e-9))
        self.theta = np.zeros((n, n_axes), dtype=np.float32)
        self.faults = np.zeros((n, n_axes), dtype=np.uint32)

    def sample(self, k: int, active: np.ndarray, x: np.ndarray, truth: np.ndarray, phi_cmd: float,
               alpha0: np.ndarray, limit: float) -> None:
        with np.errstate(invalid="ignore"):
            e = np.where(active, (phi_cmd - truth[:, 3]) / RAD, 0.0)
            self.sq += e * e
            self.count += active
            if k >= self.k_final:
                self.fin += np.abs(e)
                self.fin_count += active
            a = active
            self.q = np.where(a, np.maximum(self.q, np.abs(truth[:, 1]) / RAD), self.q)
            self.alpha = np.where(a, np.maximum(self.alpha, np.abs(truth[:, 9] - alpha0) / RAD), self.alpha)
            self.beta = np.where(a, np.maximum(self.beta, np.abs(truth[:, 10]) / RAD), self.beta)
            pos = np.max(np.abs(x[:, 12:15]), axis=1)
            self.surf = np.where(a, np.maximum(self.surf, pos), self.surf)
            self.at_limit += a & (pos >= limit - 1e-9)


def _diverged(scenario, x: np.ndarray, truth: np.ndarray) -> list[str]:
    """The runner's envelope (sil/runner.py _diverged) for every vehicle: '' inside, else the reason."""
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

    out = []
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
    row = {m: math.nan for m in METRICS}
    row.update(lost=True, reason=reason, t_end_s=0.0, faults_lon=0, faults_lat=0)
    return row


def fly_batch(flight: Flight, indices: list[int]) -> list[dict]:
    """Fly cases ``indices`` with every controller of the campaign, all vehicles stepped together.

    Returns one row per (case, controller), in case order then controller order: case index, seed,
    controller, the case's values and METRICS.
    """
    from sil.plant.sixdof import NAUX, NSTATE

    from . import cbatch

    camp = flight.campaign
    scenario = _scenario(camp)
    lib = cbatch.build(flight.gen)
    manifest = lib.manifest
    mach, alt = _condition(manifest)
    period_us, T = _period(manifest)
    duration = scenario.duration_s if camp.duration_s is None else camp.duration_s
    n_ticks = int(round(duration / T))
    cases = make_cases(camp, indices)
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
    from sil.build import SIGNALS
    from sil.plant import PlantConfig
    from sil.plant.sixdof import NAUX, NPARAM, NSTATE

    ffi = lib.ffi
    n_c = len(ctl)
    V = len(flown) * n_c
    cache: dict = {}
    x = np.zeros((V, NSTATE))
    P = np.zeros((V, NPARAM))
    u = np.zeros((V, 3))
    y_trim = np.zeros((V, len(SIGNALS)), dtype=np.float32)
    u_trim = np.zeros((V, 3), dtype=np.float32)
    adapt = np.zeros(V, dtype=np.uint8)
    alpha0 = np.zeros(V)
    delay = np.zeros(V, dtype=np.int64)
    bias = np.zeros((V, len(SIGNALS)))
    sigma = np.zeros((V, len(SIGNALS)))
    gens = []
    noise_names: list[str] = []
    rate_hz = 1.0 / T
    limit = float(PlantConfig().actuators.pos_max_deg)
    for ci, (c, tp) in enumerate(flown):
        ut, yt = _fcu_trim(tp, scenario, mach, alt, cache)
        x0 = c.initial_state(tp.state)
        err = c.sensor_errors()
        from sil.plant import SensorModel
        d = SensorModel(err, rate_hz=rate_hz).delay_samples      # the sensor model's own rounding of the delay
        noise_names = sorted(err.noise)           # the same channels for every case of a campaign
        gens.append(np.random.default_rng(err.seed))
        for k, name in enumerate(ctl):
            j = ci * n_c + k
            x[j] = x0
            P[j] = tp.params
            u[j] = tp.commands_deg
            y_trim[j] = yt
            u_trim[j] = ut
            adapt[j] = 1 if name == "adaptive" else 0
            alpha0[j] = tp.alpha_rad
            delay[j] = d
            for n, b in err.bias.items():
                if n in SIGNALS:
                    bias[j, SIGNALS.index(n)] = b
            for n, s in err.noise.items():
                if n in SIGNALS:
                    sigma[j, SIGNALS.index(n)] = s
    n_axes = len(lib.axes)
    veh = ffi.new("char[]", lib.vehicle_size * V)
    lib.lib.cb_init(veh, V, lib.ptr(y_trim, "float"), lib.ptr(u_trim, "float"))
    aux = np.zeros((V, NAUX))
    stop = np.zeros(V, dtype=np.uint8)
    done = np.full(V, -1, dtype=np.int32)
    ended_k = np.full(V, -1, dtype=np.int64)
    reason = [""] * V
    theta = np.zeros((V, n_axes), dtype=np.float32)
    faults = np.zeros((V, n_axes), dtype=np.uint32)
    sig32 = np.zeros((V, len(SIGNALS)), dtype=np.float32)
    cmd32 = np.zeros((V, 2), dtype=np.float32)
    u32 = np.zeros((V, 3), dtype=np.float32)
    px, pu, pP, paux = lib.ptr(x, "double"), lib.ptr(u, "double"), lib.ptr(P, "double"), lib.ptr(aux, "double")
    pstop, pdone = lib.ptr(stop, "uint8_t"), lib.ptr(done, "int32_t")
    psig, pcmd, pu32 = lib.ptr(sig32, "float"), lib.ptr(cmd32, "float"), lib.ptr(u32, "float")
    pad, pth, pfa = lib.ptr(adapt, "uint8_t"), lib.ptr(theta, "float"), lib.ptr(faults, "uint32_t")
    lib.lib.cb_plant_aux(V, px, pu, pP, paux)
    dmax = int(delay.max())
    hist = np.zeros((dmax + 1, V, len(SIGNALS)))
    rows = np.arange(V)
    case_of = np.arange(V) // n_c
    chunk = 400
    # one draw per noisy channel and read, in the sensor model's order (sorted channel names); the draws of
    # channels the FCU does not read are taken (same stream) and dropped
    noise_cols = [i for i, n in enumerate(noise_names) if n in SIGNALS]
    noise_sig = [SIGNALS.index(noise_names[i]) for i in noise_cols]
    Z = None
    rec = _Record(V, n_ticks, T, duration, n_axes)
    setpoints = list(scenario.setpoints)
    sp_next = 0
    phi_cmd = q_cmd = 0.0
    dt_plant = PlantConfig().dt_s
    substeps = int(round(T / dt_plant))
    if not math.isclose(substeps * dt_plant, T, rel_tol=1e-9):
        raise ValueError(f"flight-code period {T:g} s is not a whole number of plant steps {dt_plant:g} s")
    for k in range(n_ticks + 1):
        t_s = k * T
        while sp_next < len(setpoints) and setpoints[sp_next].t_s <= t_s + 1e-12:
            phi_cmd, q_cmd = setpoints[sp_next].phi_deg * RAD, setpoints[sp_next].q_deg_s * RAD
            sp_next += 1
        truth = _signals(x, aux)
        active = stop == 0
        rec.sample(k, active, x, truth, phi_cmd, alpha0, limit)
        for j, why in enumerate(_diverged(scenario, x, truth)) if _any_out(scenario, x, truth, active) else ():
            if why and stop[j] == 0:
                stop[j] = 1
                ended_k[j] = k
                reason[j] = why
        if k == n_ticks or not np.any(stop == 0):
            break
        # sensors: truth of D samples ago (the first sample repeated until the line fills), + bias, + noise
        hist[k % (dmax + 1)] = truth
        meas = hist[np.maximum(k - delay, 0) % (dmax + 1), rows] + bias
        if noise_cols:
            if k % chunk == 0:
                Z = np.stack([g.standard_normal((chunk, len(noise_names))) for g in gens], axis=1)
            z = Z[k % chunk][case_of]
            meas[:, noise_sig] = meas[:, noise_sig] + sigma[:, noise_sig] * z[:, noise_cols]
        sig32[:] = meas
        cmd32[:, 0] = phi_cmd
        cmd32[:, 1] = q_cmd
        lib.lib.cb_step(veh, V, psig, pcmd, pad, pu32, pth, pfa)
        u[:] = u32
        before = stop.copy()
        lib.lib.cb_plant_step(V, px, pu, pP, dt_plant, substeps, pstop, pdone, paux)
        for j in np.flatnonzero(stop != before):
            ended_k[j] = k + 1
            reason[j] = LOST_MODEL
        stepped = before == 0
        rec.theta[stepped] = theta[stepped]
        rec.faults[stepped] = faults[stepped]
    ax_idx = {name: i for i, name in enumerate(lib.axes)}
    for ci, (c, tp) in enumerate(flown):
        for kk, name in enumerate(ctl):
            j = ci * n_c + kk
            lost = ended_k[j] >= 0
            k_end = int(ended_k[j]) if lost else n_ticks
            n = max(int(rec.count[j]), 1)
            row = {
                "lost": bool(lost), "reason": reason[j], "t_end_s": k_end * T,
                "phi_rmse_deg": math.sqrt(rec.sq[j] / n),
                "phi_err_final_deg": (rec.fin[j] / rec.fin_count[j]) if (not lost and rec.fin_count[j]) else math.nan,
                "max_abs_q_deg_s": rec.q[j], "max_abs_alpha_dev_deg": rec.alpha[j], "max_abs_beta_deg": rec.beta[j],
                "max_abs_surface_deg": rec.surf[j], "surface_limit_frac": rec.at_limit[j] / n,
                "theta_norm_lon": float(rec.theta[j, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else math.nan,
                "theta_norm_lat": float(rec.theta[j, ax_idx["lateral"]]) if "lateral" in ax_idx else math.nan,
                "faults_lon": int(rec.faults[j, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else 0,
                "faults_lat": int(rec.faults[j, ax_idx["lateral"]]) if "lateral" in ax_idx else 0,
            }
            results[(c.index, name)] = _plain(row)


def _plain(row: dict) -> dict:
    """The METRICS of a row as plain Python values (bool, str, int, float), in order."""
    out = {}
    for m in METRICS:
        v = row[m]
        out[m] = v if isinstance(v, (bool, str)) else (int(v) if m.startswith("faults") else float(v))
    return out


def _any_out(scenario, x, truth, active) -> bool:
    """Cheap vectorised pre-check: is any active vehicle outside the envelope this tick?"""
    with np.errstate(invalid="ignore"):
        inside = (np.all(np.isfinite(x), axis=1) & (np.abs(truth[:, 9]) / RAD <= scenario.abs_alpha_deg)
                  & (np.abs(truth[:, 10]) / RAD <= scenario.abs_beta_deg))
    return bool(np.any(active & ~inside))


def fly_single(flight: Flight, index: int, seed: int | None = None) -> list[dict]:
    """Fly case ``index`` (or the case of ``seed``) with every controller through the plant's public API,
    one tick at a time: Plant (compiled kernel) with its trim, SensorModel for the sensor errors, the batch C
    step with N = 1. The reference ``fly_batch`` is checked against; rows as fly_batch."""
    from sil.build import SIGNALS
    from sil.plant import Plant, SensorModel, TrimError, VehicleLost

    from . import cbatch

    camp = flight.campaign
    scenario = _scenario(camp)
    lib = cbatch.build(flight.gen)
    mach, alt = _condition(lib.manifest)
    _, T = _period(lib.manifest)
    duration = scenario.duration_s if camp.duration_s is None else camp.duration_s
    n_ticks = int(round(duration / T))
    if seed is None:
        (case,) = make_cases(camp, [index])
    else:
        from .dispersions import case_from_seed
        case = case_from_seed(camp, index, seed)
    rows = []
    ax_idx = {name: i for i, name in enumerate(lib.axes)}
    n_axes = len(lib.axes)
    ffi = lib.ffi
    for name in camp.controllers:
        plant = Plant(case.plant_config(scenario.cl_scale_controls), backend="c")
        try:
            tp = plant.trim(mach, alt)
        except TrimError as exc:
            rows.append({"case": case.index, "seed": case.seed, "controller": name, **case.values,
                         **_lost_row(f"no trim: {exc}")})
            continue
        ut, yt = _fcu_trim(tp, scenario, mach, alt, {})
        plant.state = case.initial_state(tp.state)
        sensors = SensorModel(case.sensor_errors(), rate_hz=1.0 / T)
        veh = ffi.new("char[]", lib.vehicle_size)
        y32 = np.asarray(yt, dtype=np.float32).reshape(1, -1).copy()
        u32t = np.asarray(ut, dtype=np.float32).reshape(1, -1).copy()
        lib.lib.cb_init(veh, 1, lib.ptr(y32, "float"), lib.ptr(u32t, "float"))
        adapt = np.array([1 if name == "adaptive" else 0], dtype=np.uint8)
        sig32 = np.zeros((1, len(SIGNALS)), dtype=np.float32)
        cmd32 = np.zeros((1, 2), dtype=np.float32)
        u32 = np.zeros((1, 3), dtype=np.float32)
        theta = np.zeros((1, n_axes), dtype=np.float32)
        faults = np.zeros((1, n_axes), dtype=np.uint32)
        rec = _Record(1, n_ticks, T, duration, n_axes)
        alpha0 = np.array([tp.alpha_rad])
        limit = float(plant.config.actuators.pos_max_deg)
        setpoints = list(scenario.setpoints)
        sp_next = 0
        phi_cmd = q_cmd = 0.0
        lost, why, k_end = False, "", n_ticks
        for k in range(n_ticks + 1):
            t_s = k * T
            while sp_next < len(setpoints) and setpoints[sp_next].t_s <= t_s + 1e-12:
                phi_cmd, q_cmd = setpoints[sp_next].phi_deg * RAD, setpoints[sp_next].q_deg_s * RAD
                sp_next += 1
            s = plant.sensors()
            x = plant.state[None, :]
            truth = _sig_dict_to_row(s)[None, :]
            rec.sample(k, np.array([True]), x, truth, phi_cmd, alpha0, limit)
            w = _diverged(scenario, x, truth)[0]
            if w:
                lost, why, k_end = True, w, k
                break
            if k == n_ticks:
                break
            m = sensors.read(s)
            sig32[0] = [m[n] for n in SIGNALS]
            cmd32[0] = (phi_cmd, q_cmd)
            lib.lib.cb_step(veh, 1, lib.ptr(sig32, "float"), lib.ptr(cmd32, "float"), lib.ptr(adapt, "uint8_t"),
                            lib.ptr(u32, "float"), lib.ptr(theta, "float"), lib.ptr(faults, "uint32_t"))
            rec.theta[:] = theta
            rec.faults[:] = faults
            try:
                plant.step([float(v) for v in u32[0]], T)
            except VehicleLost:
                lost, why, k_end = True, LOST_MODEL, k + 1
                break
        n = max(int(rec.count[0]), 1)
        row = {
            "lost": lost, "reason": why, "t_end_s": k_end * T, "phi_rmse_deg": math.sqrt(rec.sq[0] / n),
            "phi_err_final_deg": (rec.fin[0] / rec.fin_count[0]) if (not lost and rec.fin_count[0]) else math.nan,
            "max_abs_q_deg_s": rec.q[0], "max_abs_alpha_dev_deg": rec.alpha[0], "max_abs_beta_deg": rec.beta[0],
            "max_abs_surface_deg": rec.surf[0], "surface_limit_frac": rec.at_limit[0] / n,
            "theta_norm_lon": float(rec.theta[0, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else math.nan,
            "theta_norm_lat": float(rec.theta[0, ax_idx["lateral"]]) if "lateral" in ax_idx else math.nan,
            "faults_lon": int(rec.faults[0, ax_idx["longitudinal"]]) if "longitudinal" in ax_idx else 0,
            "faults_lat": int(rec.faults[0, ax_idx["lateral"]]) if "lateral" in ax_idx else 0,
        }
        rows.append({"case": case.index, "seed": case.seed, "controller": name, **case.values,
                     **_plain(row)})
    return rows
