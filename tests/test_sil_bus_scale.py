"""No silent clamp between the flight code and the surface: the bus database of a design encodes its travel.

The template DBC carries surface commands at 0.001 deg in int16 (+-32.767 deg). A design whose elevator travels
+-45 deg gets a database with 0.002 deg there (sil/build.py, design_database), its generated codec and the FCU's
guard follow it, and a command of 40 deg reaches the servo as 40 deg (before: 32.7). A design within 32.767 deg
keeps the template's scales.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from sil import build, bus
from sil_support import DESIGN, ROOT, generated


def _design(tmp_path: Path, travel: float) -> Path:
    text = Path(DESIGN).read_text()
    old = '{ name = "elevator", unit = "deg", min = -30.0, max = 30.0, rate_max = 100.0 }'
    assert old in text
    f = tmp_path / f"wide{travel:g}.toml"
    f.write_text(text.replace(old, f'{{ name = "elevator", unit = "deg", min = -{travel:g}, max = {travel:g}, '
                                  'rate_max = 100.0 }'))
    return f


@pytest.fixture(scope="module")
def wide(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wide")
    gen = tmp / "gen"
    build.codegen(_design(tmp, 45.0), gen, "float32")
    return build.build(gen, tmp / "fcu")


def test_the_scale_of_a_surface_is_the_finest_that_encodes_its_travel():
    nice = sorted(m * 10.0 ** e for e in range(-3, 2) for m in (1, 2, 5))     # 0.001 ... 50
    assert build.bus_scale(30.0) == 0.001 and build.bus_scale(32.767) == 0.001
    for travel in (32.8, 45.0, 100.0, 327.67, 328.0, 1289.0):
        s = build.bus_scale(travel)
        assert any(math.isclose(s, v) for v in nice) and 32767 * s >= travel
        assert all(32767 * v < travel for v in nice if v < s * 0.999)          # nothing finer encodes it


def test_a_design_within_the_template_keeps_its_database(tmp_path):
    gen = generated(Path(DESIGN), tmp_path / "gen", "float32")
    db = build.design_database(build.load_manifest(gen))
    tpl = bus.load_dbc()
    for m in tpl.messages:
        for s in m.signals:
            t = db.get_message_by_name(m.name).get_signal_by_name(s.name)
            assert (t.scale, t.minimum, t.maximum) == (s.scale, s.minimum, s.maximum), (m.name, s.name)


def test_a_wider_travel_gets_a_coarser_scale_in_the_database_the_codec_and_the_fcu(wide):
    db = bus.load_dbc(wide.dbc)
    cmd = db.get_message_by_name("SRV_CMD_ELEV").get_signal_by_name("CMD")
    pos = db.get_message_by_name("SRV_FB_ELEV").get_signal_by_name("POS")
    assert cmd.scale == pos.scale == 0.002 and cmd.maximum == pytest.approx(65.534)
    assert db.get_message_by_name("SRV_CMD_AIL").get_signal_by_name("CMD").scale == 0.001   # its travel is 30
    header = (wide.out / "can" / "ghv.h").read_text()
    assert "0.002" in header and "ghv_srv_cmd_elev_cmd_encode" in header
    axes_c = (wide.out / "fcu_axes.c").read_text()
    assert "fcu_axes_can_cmd_max_deg[FCU_N_SURF] = { 65.5339966f, 32.7669983f, 32.7669983f }" in axes_c


def test_a_command_beyond_32_7_deg_reaches_the_servo_as_commanded(wide, tmp_path):
    from sil.inproc import InProcess

    link = InProcess(wide, tmp_path / "can.blf", tick_us=2500, initial_cmd_deg=[40.0, 0.0, 0.0])
    try:
        link.start(u_trim_deg=[40.0, 0.0, 0.0], y_trim={}, limits_deg=[45.0, 30.0, 30.0], phi_cmd_rad=0.0,
                   q_cmd_rad_s=0.0, adapt=False)
        sample = {k: 0.0 for frame in bus.SENSOR_FRAMES.values() for k in frame.values()}
        sample["mach"] = 6.0
        cmds = []
        for k in range(40):                 # 0.1 s at trim: the flight code holds the trim, 40 deg of elevator

            class Truth:
                surface_deg = (40.0, 0.0, 0.0)
                surface_rate_deg_s = (0.0, 0.0, 0.0)
            cmds.append(link.exchange(k, k * 0.0025, k * 2500, sample, Truth()))
    finally:
        link.close()
    assert all(c[0] == pytest.approx(40.0, abs=0.002) for c in cmds[1:]), cmds[:3]
