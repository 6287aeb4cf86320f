"""PIL on a SIL flight: the controller inputs the SIL's flight computer formed while flying the uncertain
vehicle with adaptation on (scenarios/c_uncertain_adaptive.toml) are replayed on the Cortex-M4 under QEMU.
The target must give its host twin's outputs and the surface commands the SIL flew, bit for bit (the SIL's
FCU is built with -ffp-contract=off too).

float32 only here: the fixed back-end needs a second SIL FCU build (about 20 s on a clean tree), which would
put make test over its time budget; `make pil` and bench/bench_firmware.py replay the fixed back-end too,
and tests/test_pil_controllers.py checks it bit for bit against its host twin and the Python model."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "firmware" / "tools"))
import fw_pil as pil  # noqa: E402
import pil_sil  # noqa: E402


@pytest.mark.parametrize("numeric", ["float32"])
def test_pil_replay_of_a_sil_flight_reproduces_its_surface_commands_bit_for_bit(numeric):
    r = subprocess.run(["make", "-s", "--no-print-directory", f"build/fw/m4-{numeric}/image.elf",
                        f"build/fw/host-{numeric}/image.elf", "fw-plugin"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    rep = pil_sil.replay(numeric, pil_sil.DEFAULT_SCENARIO, duration_s=None)
    assert rep.recording.steps == 4000  # the whole 10 s flight at 400 Hz
    assert rep.comparison.identical, rep.comparison.first
    assert rep.matches_sil
    # The flight exercised the adaptive law, not only the baseline: Theta was updated on most steps.
    for ax in rep.build.axes:
        seen = rep.comparison.status_seen[ax.name]
        assert seen["adapt_frozen"] == 0 and seen["deadzone"] < rep.recording.steps // 2
    assert rep.run.summary["overruns"] == 0
