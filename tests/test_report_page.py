"""`crmgen report` in a real browser: Debian's chromium, headless, driven by Playwright (launched on the system
browser, nothing downloaded). One report per case, shared by the tests of this module:

- the SIL's design with a short SIL run, a small campaign and the SIL tests' flight code;
- the Appendix as printed (its lateral certificate fails) with a SIL folder that does not exist.

The page's numbers are checked against what the other stages wrote (``crmgen design --json`` run on its own,
the codegen manifest, metrics.json, summary.json), each to the digits the page shows; the singular-value curves
against python-control's frequency response of the same loops.
"""

from __future__ import annotations

import json
import math
import re
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from campaign_support import gen, small
from sil_support import DESIGN, ROOT, SCENARIOS

from generator import contract
from generator.cli import main as crmgen
import tools

APPENDIX = ROOT / "vehicles" / "ghv_m6_80kft.toml"


def _report(tmp: Path, design: Path, *args: str, from_json: bool = False, robustness: bool = False
            ) -> tuple[int, Path, dict]:
    """The design JSON of ``crmgen design`` (run on its own) and the report of the design file, or of that
    JSON when ``from_json`` (with the robustness figures of ROBUSTNESS added to each axis when
    ``robustness``)."""
    truth = tmp / "design.json"
    crmgen(["design", str(design), "--json", str(truth), "--quiet"])
    if robustness:
        d = json.loads(truth.read_text())
        for ax in d["axes"].values():
            ax["robustness"] = _robustness_figures(ax)
        truth.write_text(json.dumps(d))
    out = tmp / "report"
    rc = crmgen(["report", str(truth if from_json else design), "-o", str(out), *args])
    return rc, out, json.loads(truth.read_text())


@pytest.fixture(scope="module")
def passing(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report_pass")
    g = str(gen("float32"))
    sil = tmp / "sil"
    assert crmgen(["sil", "run", str(SCENARIOS / "a_nominal_baseline.toml"), "--duration", "1", "--gen", g,
                   "--out", str(sil)]) == 0
    camp = tmp / "camp"
    assert crmgen(["campaign", str(small(tmp / "c.toml", cases=4, duration=1.0, batch=4)), "--out", str(camp),
                   "--gen", g, "--workers", "1", "--no-progress"]) == 0
    gf = str(gen("fixed"))
    verify = _verify_folder(tmp / "verify")
    rc, out, truth = _report(tmp, DESIGN, "--gen", g, "--gen", gf, "--sil", str(sil), "--campaign", str(camp),
                             "--verify", str(verify))
    return {"rc": rc, "out": out, "design": truth, "gen": Path(g), "gen_fixed": Path(gf), "sil": sil, "camp": camp,
            "verify": verify}


def _verify_folder(d: Path) -> Path:
    """A verification folder as verify/ writes it: Markdown reports, one with a table, a plot beside it and a
    link to another file of the build (which the page must not follow)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (d / "fuzz").mkdir(parents=True)
    fig, a = plt.subplots(figsize=(4, 2))
    a.plot([0, 1], [0, 1])
    fig.savefig(d / "drift.png", dpi=50)
    plt.close(fig)
    (d / "static.md").write_text("# Static analysis\n\n| tool | findings |\n|---|---|\n| cppcheck | 3 |\n\n"
                                 "![drift](drift.png)\n\n![gone](gone.png)\n\nLog: [cppcheck.log](cppcheck.log)\n")
    (d / "fuzz" / "replay.md").write_text("# Fuzz replay\n\nno crash\n")
    return d


def _robustness_figures(ax: dict) -> dict:
    """Robustness figures in the shape ``crmgen design --json`` gives them per axis (numbers made up for the
    page, with the null and "inf" a figure may be)."""
    chans = [s["name"] for s in ax["signals"]["inputs"]]

    def R(k: float) -> dict:
        return {"disk_loop_at_a_time": [{"channel": c, "alpha": 0.8 * k + 0.01 * i, "skew": 0,
                                         "gm_db": [-5.1 * k, 7.3 * k + i], "pm_deg": 39.5 * k, "omega_rad_s": 3.1 + i}
                                        for i, c in enumerate(chans)],
                "disk_multiloop": {"alpha": 0.61 * k, "gm_db": [-4.4 * k, None], "pm_deg": 31.25 * k,
                                   "omega_rad_s": 2.7},
                "output": {"classical": [{"channel": f"y{i}", "gain_margin_db": [None, 12.5 + i],
                                          "phase_margin_deg": 64.0 + i, "w_gain_crossover_rad_s": 5.5}
                                         for i in range(2)],
                           "singular_value": {"alpha": 0.7, "gain_margin_db": [-4.6, 10.4], "phase_margin_deg": 41.0,
                                              "w_alpha_rad_s": 8.25}},
                "peak_S": {"value": 1.62 * k, "db": 20 * math.log10(1.62 * k), "omega_rad_s": 4.4},
                "peak_T": {"value": 1.31, "db": 20 * math.log10(1.31), "omega_rad_s": None},
                "delay_margin_s": {"value": "inf" if k > 1 else 0.0375 * k, "omega_rad_s": 12.0, "channel": "all"}}

    return {"state_feedback": {"continuous": R(1.0), "sampled": R(0.9)},
            "output_feedback": {"continuous": R(1.2), "sampled": R(0.8)}}


@pytest.fixture(scope="module")
def failing(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report_fail")
    rc, out, truth = _report(tmp, APPENDIX, "--sil", str(tmp / "no_such_sil"), from_json=True, robustness=True)
    return {"rc": rc, "out": out, "design": truth}


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    chromium, = tools.need("chromium")          # Debian's chromium, wherever PATH has it
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        yield b
        b.close()


def _open(browser, index: Path) -> dict:
    page = browser.new_page(viewport={"width": 1280, "height": 1000})
    seen = {"console": [], "errors": [], "requests": []}
    page.on("console", lambda m: seen["console"].append((m.type, m.text)))
    page.on("pageerror", lambda e: seen["errors"].append(str(e)))
    page.on("request", lambda r: seen["requests"].append(r.url))
    page.goto(index.resolve().as_uri(), wait_until="load")
    seen["page"] = page
    seen["url"] = index.resolve().as_uri()
    return seen


@pytest.fixture(scope="module")
def pass_page(browser, passing):
    s = _open(browser, passing["out"] / "index.html")
    yield s
    s["page"].close()


@pytest.fixture(scope="module")
def fail_page(browser, failing):
    s = _open(browser, failing["out"] / "index.html")
    yield s
    s["page"].close()


def _cells(page) -> list[tuple[str, str]]:
    """(data-src, text) of every sourced number; a frequency at a grid end as ("SRC@DC" or "SRC@inf", text)."""
    return [(s + (f"@{at}" if at else ""), t) for s, t, at in page.eval_on_selector_all(
        "[data-src]", "els => els.map(e => [e.dataset.src, e.textContent.trim(), e.dataset.at || ''])")]


def _at(obj, path: str):
    path = path.split("@")[0]
    for part in path.split("."):
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    return obj


ABSENT = {"none", "never", "-", "lost"}   # how the page shows an absent figure


def _agrees(shown: str, value, src: str = "") -> bool:
    """The shown text is the value rounded to the digits shown. None is an infinite bound where the source is
    one (a gain margin's lower bound -inf, its upper bound +inf, a phase margin inf), else an absent figure; a
    frequency at the margin grid's end (``src`` ending @DC or @inf) is worded so, never shown as a number."""
    from generator.margins import W_MAX, W_MIN

    path = src.split("@")[0]
    if src.endswith("@DC"):
        return shown.startswith("at DC") and value is not None and (value == 0.0 or value <= W_MIN * 1.01)
    if src.endswith("@inf"):
        return shown.startswith("beyond the grid") and value is not None and value >= W_MAX * 0.99
    if value == "inf" or value is None and re.search(r"(gain_margin_db|gm_db)\.1$", path):
        return shown == "+inf"
    if value is None and re.search(r"(gain_margin_db|gm_db)\.0$", path):
        return shown == "-inf"
    if value is None and path.endswith("phase_margin_deg"):
        return shown == "inf"
    if value is None:
        return shown in ABSENT
    if isinstance(value, bool):
        return shown == ("yes" if value else "no")
    d = Decimal(shown)
    half_ulp = 0.5 * 10.0 ** d.as_tuple().exponent
    return abs(float(d) - float(value)) <= half_ulp * (1 + 1e-9) + 1e-300


def _sources(passing) -> dict:
    manifests = {m["numeric"]: m for m in (json.loads((passing[k] / "manifest.json").read_text())
                                            for k in ("gen", "gen_fixed"))}
    metrics = {str(p.parent.relative_to(passing["sil"])): json.loads(p.read_text())
               for p in passing["sil"].rglob("metrics.json")}
    summary = json.loads((passing["camp"] / "summary.json").read_text())
    return {"design": {"": passing["design"]}, "manifest": manifests, "metrics": metrics,
            "campaign": {passing["camp"].name: summary}}


# -- loading -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["pass_page", "fail_page"])
def test_page_loads_from_file_without_console_errors_or_outside_requests(which, request):
    s = request.getfixturevalue(which)
    assert s["errors"] == []
    assert [m for m in s["console"] if m[0] in ("error", "warning")] == []
    outside = [u for u in s["requests"] if u != s["url"] and not u.startswith("data:")]
    assert outside == []
    html = s["page"].content()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)""", html)
    assert "@import" not in html and "url(http" not in html


@pytest.mark.parametrize("which,min_plots", [("pass_page", 8 + 1 + 1), ("fail_page", 8)])
def test_every_plot_has_a_rendered_size(which, min_plots, request):
    page = request.getfixturevalue(which)["page"]
    sizes = page.eval_on_selector_all(
        "figure.plot svg, figure.plot img",
        "els => els.map(e => { const r = e.getBoundingClientRect();"
        " return [e.tagName, r.width, r.height, e.tagName === 'IMG' ? e.naturalWidth : 1]; })")
    assert len(sizes) >= min_plots
    for tag, w, h, natural in sizes:
        assert w > 200 and h > 100 and natural > 0, (tag, w, h, natural)


def test_each_inline_figure_has_its_png_beside_the_page(passing, pass_page):
    import matplotlib.image as mpimg

    figs = pass_page["page"].eval_on_selector_all(
        "figure.plot[id^=fig-] svg", "els => els.map(e => [e.closest('figure').id.slice(4),"
        " e.viewBox.baseVal.width, e.viewBox.baseVal.height])")
    assert len(figs) == 5 * len(passing["design"]["axes"])
    for name, w, h in figs:
        img = mpimg.imread(passing["out"] / f"{name}.png")
        assert img.shape[1] / img.shape[0] == pytest.approx(w / h, rel=0.02), name


def test_ids_on_the_page_are_unique(pass_page):
    ids = pass_page["page"].eval_on_selector_all("[id]", "els => els.map(e => e.id)")
    assert len(ids) > 100 and len(set(ids)) == len(ids)


def test_verification_reports_are_rendered_with_their_images_inline(passing, pass_page):
    import matplotlib.image as mpimg

    page = pass_page["page"]
    sec = page.locator("#verification").locator("xpath=following-sibling::*")
    text = " ".join(sec.all_inner_texts())
    assert "static.md" in text and "fuzz/replay.md" in text and "no crash" in text
    cells = page.eval_on_selector_all("div.md table td", "tds => tds.map(t => t.textContent)")
    assert cells[:2] == ["cppcheck", "3"]
    png = mpimg.imread(passing["verify"] / "drift.png")
    widths = page.eval_on_selector_all("div.md img", "ims => ims.map(i => [i.naturalWidth, i.naturalHeight])")
    assert widths == [[png.shape[1], png.shape[0]]]
    assert page.eval_on_selector_all("div.md a[href]", "as => as.length") == 0
    # an image the report does not have beside it is named, and nothing of its tag is left over
    assert "[image gone.png not found beside static.md]" in text and "alt=" not in text


# -- numbers -------------------------------------------------------------------------------------------------

def test_table_numbers_equal_the_design_json(passing, pass_page):
    cells = [(s, t) for s, t in _cells(pass_page["page"]) if s.startswith("design::")]
    design = passing["design"]
    bad = [(s, t, _at(design, s[8:])) for s, t in cells if not _agrees(t, _at(design, s[8:]), s)]
    assert bad == []
    shown = {s[8:] for s, _ in cells}
    # every check has the pass criterion the generator states for it
    assert "criterion not documented" not in pass_page["page"].inner_text("body")
    for name, ax in design["axes"].items():
        for check in ax["checks"]:
            assert f"axes.{name}.checks.{check}.value" in shown
        for key in ("A", "B", "C", "Kx"):
            M = ax[key]
            assert all(f"axes.{name}.{key}.{i}.{j}" in shown for i in range(len(M)) for j in range(len(M[0])))
        if ax.get("sampled_margins"):      # the sampled margins beside the continuous ones
            assert {f"axes.{name}.sampled_margins.{k}.gain_margin_db.{i}" for k in ("classical", "singular_value")
                    for i in (0, 1)} <= shown
        for loop in ("state_feedback", "output_feedback", "classical", "classical_output_feedback"):
            assert f"axes.{name}.margins.{loop}.phase_margin_deg" in shown
            assert f"axes.{name}.margins.{loop}.gain_margin_db.0" in shown


def test_table_numbers_equal_the_manifest_sil_metrics_and_campaign_summary(passing, pass_page):
    src = _sources(passing)
    cells = [(s, t) for s, t in _cells(pass_page["page"]) if not s.startswith("design::")]
    kinds = {s.split(":")[0] for s, _ in cells}
    assert kinds == {"manifest", "metrics", "campaign"}
    for s, t in cells:
        kind, tag, path = s.split(":", 2)
        assert _agrees(t, _at(src[kind][tag], path), s), (s, t)
    # the fixed-point formats table: one row per signal element of the manifest, none left out
    for ax in src["manifest"]["fixed"]["axes"]:
        name = ax["name"]
        rows = pass_page["page"].eval_on_selector_all(f"#formats-fixed-{name} tr", "rs => rs.length - 1")
        assert rows == sum(len(v) for v in ax["formats"].values())


def test_generated_files_are_listed_with_their_sha256_and_size(passing, pass_page):
    import hashlib

    for numeric, key in (("float32", "gen"), ("fixed", "gen_fixed")):
        rows = pass_page["page"].eval_on_selector_all(
            f"#files-{numeric} tr", "rs => rs.slice(1).map(r => Array.from(r.cells).map(c => c.textContent.trim()))")
        listed = {r[0]: r for r in rows}
        m = json.loads((passing[key] / "manifest.json").read_text())
        assert set(listed) == {e["path"] for e in m["files"]}
        for name, r in listed.items():
            data = (passing[key] / name).read_bytes()
            assert r[2] == str(len(data)) and r[3] == hashlib.sha256(data).hexdigest() and r[4] == "pass"


def test_summary_names_every_sil_run_and_campaign_controller(passing, pass_page):
    page = pass_page["page"]
    text = page.inner_text("#summary-sil")
    assert "a_nominal_baseline" in text
    summary = json.loads((passing["camp"] / "summary.json").read_text())
    body = page.inner_text("body")
    for c in summary["controllers"]:
        assert f"{c} lost {summary['controllers'][c]['lost']} of {summary['controllers'][c]['flights']}" in body
    assert passing["rc"] == 0


# -- printing ------------------------------------------------------------------------------------------------

def test_page_prints_to_pdf(pass_page, tmp_path):
    pdf = pass_page["page"].pdf(path=str(tmp_path / "report.pdf"), format="A4", print_background=True)
    assert pdf[:5] == b"%PDF-"
    pages = len(re.findall(rb"/Type\s*/Page[^s]", pdf))
    assert pages >= 4
    assert (tmp_path / "report.pdf").stat().st_size == len(pdf)


# -- a failed certificate, a missing SIL folder ------------------------------------------------------------

def test_failed_certificate_and_missing_sil_folder_are_stated_on_the_page(failing, fail_page):
    page = fail_page["page"]
    failed = [k for k, c in failing["design"]["axes"]["lateral"]["checks"].items() if not c["ok"]]
    assert failed and failing["rc"] == 1
    banner = page.inner_text("#certificate-verdict")
    assert "FAIL" in banner and "lateral" in banner and all(k in banner for k in failed)
    verdicts = dict(page.eval_on_selector_all(
        "#certificate-lateral tr", "rs => rs.slice(1).map(r => [r.cells[0].textContent, r.cells[3].textContent])"))
    assert all(verdicts[k] == "FAIL" for k in failed)
    assert "does not exist" in page.inner_text("#notes") and "no_such_sil" in page.inner_text("#notes")
    assert page.is_visible("#no-sil")
    assert "codegen (float32) refuses axis lateral" in page.inner_text("#notes")
    bad = [(s, t) for s, t in _cells(page) if s.startswith("design::")
           and not _agrees(t, _at(failing["design"], s[8:]), s)]
    assert bad == []
    # with no flight code given, codegen generated the axis it accepts into the report's folder
    for numeric in ("float32", "fixed"):
        files = page.eval_on_selector_all(f"#files-{numeric} tr", "rs => rs.slice(1).map(r => r.cells[0].textContent)")
        assert {"ghv_lon.c", "ghv_lon.h"} <= set(files) and not any(f.startswith("ghv_lat") for f in files)
        m = json.loads((failing["out"] / "gen" / numeric / "manifest.json").read_text())
        assert [a["name"] for a in m["axes"]] == ["longitudinal"]


def test_the_same_inputs_give_the_same_bytes(failing, tmp_path):
    again = tmp_path / "again"
    crmgen(["report", str(failing["out"].parent / "design.json"), "-o", str(again), "--sil",
            str(failing["out"].parent / "no_such_sil")])
    names = sorted(p.name for p in failing["out"].glob("*.*"))
    assert "index.html" in names and len(names) == 1 + 5 * len(failing["design"]["axes"])
    assert sorted(p.name for p in again.glob("*.*")) == names
    for n in names:
        assert (again / n).read_bytes() == (failing["out"] / n).read_bytes(), n


# -- the curves behind the margins ---------------------------------------------------------------------------

def test_singular_value_curves_match_python_control_frequency_responses(passing):
    import control

    from generator.margins import sv_margins_from_peaks
    from review import figures, page

    design = passing["design"]
    ax = design["axes"]["lateral"]
    sampled = page.sampled_loops(design, "lateral")
    curves = figures.sigma_curves(ax, sampled)
    loops = list(figures.loops(ax).values()) + [sampled["sf"], sampled["of"]]
    assert len(curves) == len(loops) == 4
    for c, lp in zip(curves, loops):
        sys_ = control.ss(lp.A, lp.B, lp.C, 0) if lp.dt is None else control.ss(lp.A, lp.B, lp.C, 0, lp.dt)
        for k in np.linspace(0, c["w"].size - 1, 25).astype(int):
            w = c["w"][k]
            Lw = np.atleast_2d(sys_(1j * w) if lp.dt is None else sys_(np.exp(1j * w * lp.dt)))
            I = np.eye(Lw.shape[0])
            assert c["a"][k] == pytest.approx(np.linalg.svd(I + Lw, compute_uv=False)[-1], rel=1e-7)
            assert c["b"][k] == pytest.approx(np.linalg.svd(I + np.linalg.inv(Lw), compute_uv=False)[-1], rel=1e-6)
        # no point of a curve lies below the alpha and beta marked on it
        assert float(np.min(c["a"])) >= c["alpha"][1] * (1 - 1e-9)
        assert float(np.min(c["b"])) >= c["beta"][1] * (1 - 1e-9)
    assert curves[1]["alpha"][1] == ax["margins"]["output_feedback"]["alpha"]
    # the sampled output-feedback marks give codegen's sampled margins (manifest.json)
    ofs = curves[3]
    mg = sv_margins_from_peaks(1.0 / ofs["alpha"][1], 1.0 / ofs["beta"][1])
    disc = contract.read(passing["gen"]).axis("lateral").raw["discrete_closed_loop"]
    sv = disc["margins"]["discrete"]["singular_value"]
    assert mg["phase_margin_deg"] == pytest.approx(sv["phase_margin_deg"], rel=1e-12)
    assert mg["gain_margin_db"] == pytest.approx(sv["gain_margin_db"], rel=1e-12)


# -- bad input -----------------------------------------------------------------------------------------------

def test_a_file_that_is_not_a_design_object_is_refused_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "x.json"
    bad.write_text('{"vehicle": "v"}')
    assert crmgen(["report", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0] and "design_file" in err[0]
    assert not (tmp_path / "o" / "index.html").exists()


# -- the checks themselves bite -----------------------------------------------------------------------------

@pytest.mark.parametrize("shown,value,src,ok", [
    ("+inf", None, "design::axes.x.margins.classical.gain_margin_db.1", True),
    ("-inf", None, "design::axes.x.margins.classical.gain_margin_db.1", False),   # +inf shown as -inf
    ("-inf", None, "design::axes.x.margins.classical.gain_margin_db.0", True),
    ("+inf", None, "design::axes.x.margins.classical.gain_margin_db.0", False),
    ("inf", None, "design::axes.x.margins.classical.phase_margin_deg", True),
    ("none", None, "design::axes.x.margins.classical.phase_margin_deg", False),
    ("-8.21", -8.2149, "design::x", True), ("-8.22", -8.2149, "design::x", False),
    ("at DC (grid start)", 1.0001e-4, "design::x.w_beta_rad_s@DC", True),
    ("at DC (grid start)", 2.0, "design::x.w_beta_rad_s@DC", False),
    ("beyond the grid (w -> inf)", 9.999e6, "design::x.w_alpha_rad_s@inf", True),
    ("beyond the grid (w -> inf)", 1e3, "design::x.w_alpha_rad_s@inf", False),
])
def test_the_page_check_tells_signs_and_grid_ends_apart(shown, value, src, ok):
    assert _agrees(shown, value, src) is ok


def _lqr_weights(design_file: Path) -> dict:
    import tomllib

    d = tomllib.loads(design_file.read_text())
    out = {}
    for name, ax in d["axes"].items():
        for key in ("Q", "R"):
            v = np.array(ax["lqr"][key], dtype=float)
            out[(name, key)] = np.diag(v) if v.ndim == 1 else v
    return out


@pytest.mark.parametrize("which,design_file", [("pass_page", DESIGN), ("fail_page", APPENDIX)])
def test_the_lqr_weights_are_read_from_the_design_object_and_are_the_design_files(which, design_file, request):
    """Q and R of the LQR per axis, sourced from the design object (the failing page is made from a design JSON
    with no design file beside it), every entry shown and equal to the design file's weight (tomllib: a
    diagonal given as its list)."""
    want = _lqr_weights(design_file)
    seen = set()
    for src, text in _cells(request.getfixturevalue(which)["page"]):
        parts = src.split("::")[-1].split(".")
        if len(parts) == 6 and parts[0] == "axes" and parts[2] == "lqr":
            name, key, i, j = parts[1], parts[3], int(parts[4]), int(parts[5])
            assert _agrees(text, float(want[(name, key)][i, j])), (src, text)
            seen.add((name, key, i, j))
    assert seen == {(name, key, i, j) for (name, key), M in want.items()
                    for i in range(M.shape[0]) for j in range(M.shape[1])}


def calc_problems(cells: list[tuple[str, str]], design: dict, sources: dict) -> list:
    """Each number the report computes (data-calc), recomputed here from its inputs with numpy, scipy and
    python-control; the cells whose text is not that number to the digits shown."""
    import control
    import scipy.linalg

    bad = []
    for calc, text in cells:
        kind, _, arg = calc.partition(":")
        if kind == "blank":
            truth = None
        elif kind == "sub":
            a, b = (_at(sources["manifest"][x.split(":")[1]], x.split(":", 2)[2]) for x in arg.split("|"))
            truth = None if a is None or b is None else b - a
        elif kind == "pow2neg":
            truth = 2.0 ** -_at(sources["manifest"][arg.split(":")[1]], arg.split(":", 2)[2])
        elif kind == "per":
            truth = 1e6 / _at(sources["manifest"][arg.split(":")[1]], arg.split(":", 2)[2])
        elif kind in ("norm2", "cond"):
            M = np.array(_at(design, arg.split("::")[1]), dtype=float)
            truth = float(scipy.linalg.svdvals(M)[0] if kind == "norm2" else np.linalg.cond(M))
        elif kind == "damp":
            name, which, field = arg.split(":")
            ax = design["axes"][name]
            A, B, C, Kx, L = (np.array(ax[k], dtype=float) for k in ("A", "B", "C", "Kx", "L"))
            M = A + B @ Kx.T + (L @ C if which == "crm" else 0.0)
            wn, zeta, poles = control.damp(control.ss(M, np.zeros((M.shape[0], 1)), np.zeros((1, M.shape[0])), 0),
                                           doprint=False)
            vals = {"re": poles.real, "im": np.abs(poles.imag), "wn": wn, "zeta": zeta,
                    "tau": [1.0 / -p.real if p.real < 0 else None for p in poles]}[field]
            if not any(_agrees(text, v) for v in vals):
                bad.append((calc, text))
            continue
        elif kind == "count":
            name, what = arg.split(":")
            ax = design["axes"][name]
            A, C = np.array(ax["A"]), np.array(ax["C"])
            n, m, n_e = A.shape[0], np.array(ax["B"]).shape[1], len(ax["signals"]["regulated"])
            nu = next(k for k in range(1, n + 1) if np.linalg.matrix_rank(
                np.vstack([C @ np.linalg.matrix_power(A, i) for i in range(k)])) == n)
            truth = {"n": n, "params": n * m, "code_states": n + n_e, "classical_states": 2 * m * nu,
                     "classical_params": 2 * m * m * nu}[what]
            if text != str(truth):
                bad.append((calc, text, truth))
            continue
        elif kind == "bytes":
            numeric, path = arg.split(":", 1)
            truth = (sources["gen_folders"][numeric] / path).stat().st_size
            if text != str(truth):
                bad.append((calc, text, truth))
            continue
        elif kind == "rho":
            ax = next((a for a in sources["manifest"]["float32"]["axes"] if a["name"] == arg), None)
            if ax is None:
                continue            # no flight code of that axis: no second figure to hold the page's to
            truth = ax["discrete_closed_loop"]["spectral_radius"]
        else:
            bad.append((calc, text, "unknown kind"))
            continue
        if not _agrees(text, truth):
            bad.append((calc, text, truth))
    return bad


def _calc_cells(page) -> list[tuple[str, str]]:
    return page.eval_on_selector_all("[data-calc]", "els => els.map(e => [e.dataset.calc, e.textContent.trim()])")


def test_every_number_is_sourced_or_computed_and_each_computed_one_agrees(passing, pass_page):
    page = pass_page["page"]
    unsourced = page.eval_on_selector_all(".num:not([data-src]):not([data-calc])", "els => els.map(e => e.outerHTML)")
    assert unsourced == []
    src = _sources(passing)
    src["gen_folders"] = {"float32": passing["gen"], "fixed": passing["gen_fixed"]}
    cells = _calc_cells(page)
    kinds = {c.split(":")[0] for c, _ in cells}
    assert {"sub", "pow2neg", "per", "norm2", "cond", "damp", "count", "bytes", "rho"} <= kinds
    assert calc_problems(cells, passing["design"], src) == []
    # and the check sees a computed number that is off in its last digit shown
    c, t = next((c, t) for c, t in cells if c.startswith("damp:"))
    d = Decimal(t)
    wrong = str(d + Decimal(3).scaleb(d.as_tuple().exponent))
    assert calc_problems([(c, wrong)], passing["design"], src) != []


# -- print layout -----------------------------------------------------------------------------------------------

#: A4 less the @page margins (12 mm each side), in CSS pixels (96 per inch).
PRINT_WIDTH_PX = int((210 - 2 * 12) / 25.4 * 96)


def print_overflow(page) -> list:
    """Every table, figure or cell whose rendered box runs past the printed page's width (print media, the
    width of A4 inside the @page margins): (id or tag, right edge px)."""
    page.emulate_media(media="print")
    page.set_viewport_size({"width": PRINT_WIDTH_PX, "height": 1000})
    return page.eval_on_selector_all(
        "table, figure, th, td, pre, img, svg",
        f"els => els.map(e => [e.id || e.closest('[id]')?.id || e.tagName, e.getBoundingClientRect().right])"
        f".filter(x => x[1] > {PRINT_WIDTH_PX} + 0.5)")


@pytest.mark.parametrize("which", ["passing", "failing"])
def test_no_table_is_cut_in_print(which, request, browser, tmp_path):
    s = _open(browser, request.getfixturevalue(which)["out"] / "index.html")
    page = s["page"]
    try:
        assert "@page" in page.content()
        assert print_overflow(page) == []
        # the check sees a table wider than the page
        page.evaluate("() => { const t = document.createElement('table'); t.id = 'too-wide';"
                      " t.innerHTML = '<tr><td class=num style=\"min-width: 1200px\">1</td></tr>';"
                      " document.body.appendChild(t); }")
        assert any(x[0] == "too-wide" for x in print_overflow(page))
        pdf = page.pdf(path=str(tmp_path / "r.pdf"), format="A4", print_background=True)
        assert pdf[:5] == b"%PDF-"
    finally:
        page.close()


def test_table_of_contents_links_every_section(pass_page):
    page = pass_page["page"]
    hrefs = page.eval_on_selector_all("nav#toc a[href]", "as => as.map(a => a.getAttribute('href'))")
    ids = set(page.eval_on_selector_all("[id]", "els => els.map(e => e.id)"))
    assert len(hrefs) > 10 and all(h.startswith("#") and h[1:] in ids for h in hrefs)
    assert {"#summary", "#flight-code", "#sil", "#campaign", "#verification"} <= set(hrefs)


# -- the failing design: every number of its invalid loop flagged ------------------------------------------

def test_every_margin_of_the_unstable_sampled_loop_is_flagged(failing, fail_page):
    import matplotlib.image as mpimg

    from review import figures

    page = fail_page["page"]
    assert "INVALID" in page.inner_text("#invalid-lateral") and "1.042" in page.inner_text("#invalid-lateral")
    for tid in ("margins-lateral", "channels-lateral") + tuple(
            f"robust-lateral-{lp}-{how}" for lp in ("state_feedback", "output_feedback")
            for how in ("continuous", "sampled")):
        # every number of ours (the paper's published reference beside them is not of this loop)
        flags = page.eval_on_selector_all(f"#{tid} td[data-src]:not([data-src*='.reference.'])",
                                          "tds => tds.map(t => t.dataset.invalid || '')")
        assert flags and all("unstable" in f for f in flags), tid
    # the summary's lateral margins too, and nothing of the stable axis
    rows = page.eval_on_selector_all("#summary-margins tr", "rs => rs.slice(1).map(r => [r.cells[0].textContent,"
                                     " Array.from(r.querySelectorAll('td[data-src]:not([data-src*=\".reference.\"])'))"
                                     ".map(t => !!t.dataset.invalid)])")
    assert rows and all(all(f) == (ax == "lateral") and f for ax, f in rows)
    assert page.eval_on_selector_all("#margins-longitudinal td[data-invalid]", "t => t.length") == 0
    rgb = tuple(int(figures.STAMP_COLOR[i:i + 2], 16) / 255 for i in (1, 3, 5))
    for kind in ("poles", "sigma", "bode", "nichols", "step"):
        for name, stamped in (("lateral", True), ("longitudinal", False)):
            img = mpimg.imread(failing["out"] / f"{name}_{kind}.png")[..., :3]
            n = np.count_nonzero(np.all(np.abs(img - rgb) < 1 / 255, axis=-1))
            assert bool(n > 200) == stamped, (name, kind, n)


def test_robustness_figures_are_shown_when_the_design_object_has_them(failing, fail_page, passing, pass_page):
    page = fail_page["page"]
    shown = dict(_cells(page))
    for name, ax in failing["design"]["axes"].items():
        def leaves(obj, path):
            if isinstance(obj, dict):
                for k, v in obj.items():
                    if k not in ("channel", "skew"):
                        yield from leaves(v, f"{path}.{k}")
            elif isinstance(obj, list):
                for i, v in enumerate(obj):
                    yield from leaves(v, f"{path}.{i}")
            else:
                yield path, obj
        paths = list(leaves(ax["robustness"], f"axes.{name}.robustness"))
        assert len(paths) > 40
        for path, value in paths:
            text = shown.get(f"design::{path}")
            assert text is not None, path
            assert _agrees(text, value, path), (path, text, value)
        assert shown[f"design::axes.{name}.robustness.output_feedback.continuous.delay_margin_s.value"] == "+inf"
    # the passing page: one block per axis, loop and kind of loop the design object holds (a design object
    # without the key shows none: tests/test_report_figures.py)
    want = sum(1 for ax in passing["design"]["axes"].values() for loop in ax["robustness"].values()
               for how in ("continuous", "sampled") if loop.get(how))
    assert want == 8
    assert pass_page["page"].eval_on_selector_all("table[id^=robust-]", "t => t.length") == want


def test_an_axis_without_lqr_weights_shows_none_and_one_with_them_sources_each_entry():
    """review.page._adaptive on a committed record's axis (a record carries no lqr key, like a design object of
    an older crmgen): only the LMI's Q and lqr_given false; with an lqr entry, Q (n x n) and R (m x m) appear, every
    entry sourced from the design object's axes.AXIS.lqr."""
    from generator import record
    from review import page

    ax = record.read(record.path_for(DESIGN))["axes"]["lateral"]
    assert "lqr" not in ax
    ax = dict(ax, Q=np.eye(len(ax["A"])).tolist())        # the LMI's Q, which a record does not carry either
    bare = page._adaptive("lateral", ax)
    assert not bare["lqr_given"] and len(bare["weights"]) == 1
    n, m = len(ax["A"]), len(ax["B"][0])
    Q, R = np.arange(n * n, dtype=float).reshape(n, n), np.arange(m * m, dtype=float).reshape(m, m) + 1.0
    full = page._adaptive("lateral", dict(ax, lqr={"Q": Q.tolist(), "R": R.tolist()}))
    assert full["lqr_given"] and len(full["weights"]) == 3
    for w, M, key in ((full["weights"][1], Q, "Q"), (full["weights"][2], R, "R")):
        cells = [c for row in w["rows"] for c in row["cells"]]
        assert len(cells) == M.size
        assert all(c["src"] == f"design::axes.lateral.lqr.{key}.{k // M.shape[1]}.{k % M.shape[1]}"
                   for k, c in enumerate(cells)), cells[:3]
