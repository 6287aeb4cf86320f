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


def _report(tmp: Path, design: Path, *args: str, from_json: bool = False) -> tuple[int, Path, dict]:
    """The design JSON of ``crmgen design`` (run on its own) and the report of the design file, or of that
    JSON when ``from_json``."""
    truth = tmp / "design.json"
    crmgen(["design", str(design), "--json", str(truth), "--quiet"])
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


@pytest.fixture(scope="module")
def failing(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report_fail")
    rc, out, truth = _report(tmp, APPENDIX, "--sil", str(tmp / "no_such_sil"), from_json=True)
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
    return page.eval_on_selector_all("[data-src]", "els => els.map(e => [e.dataset.src, e.textContent.trim()])")


def _at(obj, path: str):
    for part in path.split("."):
        obj = obj[int(part)] if isinstance(obj, list) else obj[part]
    return obj


ABSENT = {"none", "inf", "+inf", "-inf", "never", "-"}   # how the page shows None: infinite or absent


def _agrees(shown: str, value) -> bool:
    """The shown text is the value rounded to the digits shown (None: an infinite or absent figure)."""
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
    assert len(figs) == 4 * len(passing["design"]["axes"])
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
    bad = [(s, t, _at(design, s[8:])) for s, t in cells if not _agrees(t, _at(design, s[8:]))]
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
        assert _agrees(t, _at(src[kind][tag], path)), (s, t)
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
           and not _agrees(t, _at(failing["design"], s[8:]))]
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
    assert "index.html" in names and len(names) == 1 + 4 * len(failing["design"]["axes"])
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
