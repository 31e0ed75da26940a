"""``hpsnet report``: the self-contained HTML page, checked as text and in a real headless browser.

* The page on a small coupled model written here (a mass on a spring, pushed by a force source and by
  a cylinder that a pump feeds through a pipe and an orifice; its name has markup and dollars): every section is there, the modal
  table against the closed form sqrt(k/m)/2π, the roots table against ``hpsnet roots --json``, the
  model's text HTML-escaped, nothing loaded from outside the page (every ``src``/``href`` is a
  ``data:`` URI or a fragment; no script).
* A purely mechanical model: the roots section is skipped with a note; bad input is a one-line error.
* The browser: playwright drives the system Chromium (``/usr/bin/chromium``, fresh profile, no
  network services): the page loads with no console error and no failed request, every image has
  decoded (naturalWidth > 0), and a full-page screenshot is not blank (pixel variance, and the image
  area itself has contrast).  Without Chromium or playwright the browser tests SKIP locally and FAIL
  when ``HPSNET_REQUIRE_BROWSER=1`` (CI sets it, .ci/run).
* The bundled hps_typical model's report (about 10 s) in the browser too.
"""
from __future__ import annotations

import json
import math
import os
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
BROWSER_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync"]

M, K, D = 2.0, 4.0e4, 20.0
SMALL = f"""
# A small coupled layout for the report's tests.
[model]
name = "small <coupled> & $test$"
description = "mass-spring with a pump-fed cylinder"

[parameters]
# Provenance: "assumed" = chosen for the test.
m = "{M} kg"           # assumed: the moving mass
k = "{K} N/m"        # assumed: <b>spring</b> & "quotes"
A_p = "5e-4 m^2"     # assumed: piston area

[fluid]
density = "816 kg/m^3"              # oil
bulk_modulus = "1.6e9 Pa"
kinematic_viscosity = "7e-6 m^2/s"

[components.mass]
type = "translational.Mass"
m = "m"

[components.spring]
type = "translational.Spring"
k = "k"

[components.body]
type = "translational.Fixed"

[components.push]            # the <input> force
type = "translational.ForceSource"
F = "ramp(0, 0.01, 0, 10)"

[components.pump]
type = "hydraulic.Pump"
flow = "2e-5 m^3/s"          # assumed

[components.line]
type = "hydraulic.Pipe"
length = "0.5 m"
inner_radius = "4 mm"
wall_thickness = "2 mm"
wall_modulus = "2.1e11 Pa"
n_segments = 2

[components.orifice]
type = "hydraulic.Orifice"
area = "2e-6 m^2"

[components.cyl]
type = "hydraulic.Cylinder"
piston_area = "A_p"
volume = "5e-5 m^3"

[components.tank]
type = "hydraulic.Tank"

[[connections]]
ports = ["pump.out", "line.a"]
[[connections]]
ports = ["line.b", "orifice.a", "cyl.A"]
[[connections]]
ports = ["orifice.b", "cyl.B", "tank.port"]
[[connections]]
ports = ["mass.flange", "spring.a", "cyl.rod", "push.flange"]
[[connections]]
ports = ["spring.b", "cyl.housing", "body.flange"]

[analysis.signals]
position = "mass"
pressure = "cyl.A"

[scenarios.push]
description = "force ramp to 10 N over 10 ms"
t_end = 0.05
sample_rate = 4000
"""
RECT = ["--re", "-3000", "10", "--im", "1", "15000"]

MECHANICAL = f"""
[model]
name = "oscillator"

[parameters]
m = "{M} kg"         # a mass
k = "{K} N/m"        # a spring

[components.mass]
type = "translational.Mass"
m = "m"
[components.spring]
type = "translational.Spring"
k = "k"
d = "{D} N*s/m"
[components.ground]
type = "translational.Fixed"
[components.push]
type = "translational.ForceSource"
F = "1"

[[connections]]
ports = ["mass.flange", "spring.a", "push.flange"]
[[connections]]
ports = ["spring.b", "ground.flange"]
"""


class _Refs(HTMLParser):
    """Every tag and every ``src``/``href`` of a page."""

    def __init__(self):
        super().__init__()
        self.tags, self.refs = [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in ("src", "href", "srcset", "data", "action", "poster"):
                self.refs.append(v or "")


@pytest.fixture(scope="module")
def small_report(tmp_path_factory, cache_dir):
    """(model path, html path, JSON of the command) of the small model's report with its scenario."""
    from hpsnet.cli.app import main

    d = tmp_path_factory.mktemp("report")
    model = d / "small.toml"
    model.write_text(SMALL)
    out = d / "small.html"
    import contextlib
    import io

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = main(["report", str(model), "--out", str(out), "--scenario", "push", "--json", *RECT])
    assert code == 0, err.getvalue()
    assert "[hpsnet] report:" in err.getvalue()          # progress on stderr
    return model, out, json.loads(buf.getvalue())


# ------------------------------------------------------------------------------ the page as text
def test_sections_and_statuses(small_report):
    _, out, res = small_report
    status = {s["key"]: s["status"] for s in res["sections"]}
    assert list(status) == ["summary", "modal", "roots", "time", "frf"]
    assert all(status[k] == "ok" for k in ("summary", "modal", "roots", "time")), res
    assert status["frf"] == "ok", res
    text = out.read_text()
    assert res["bytes"] == len(text.encode("utf-8"))
    for title in ("Model summary", "Modal analysis", "Certified roots", "Time-domain scenarios", "Frequency response"):
        assert f"{title}" in text
    # plots embedded: the mode shapes, the |det| map, the scenario, and the FRF when hpsnet.analysis.frf exists
    n_img = len(re.findall(r"<img ", text))
    assert n_img == 4


def test_self_contained_and_escaped(small_report):
    _, out, _ = small_report
    text = out.read_text()
    p = _Refs()
    p.feed(text)
    assert "script" not in p.tags and "link" not in p.tags and "iframe" not in p.tags
    assert p.refs and all(r.startswith("data:image/png;base64,") or r.startswith("#") for r in p.refs), \
        [r[:40] for r in p.refs if not r.startswith(("data:", "#"))]
    assert "http://" not in text and "https://" not in text
    # the model's own text, escaped: the name, a comment with markup and quotes, a component comment
    assert "small &lt;coupled&gt; &amp; $test$" in text and "small <coupled>" not in text
    assert "assumed: &lt;b&gt;spring&lt;/b&gt; &amp; &quot;quotes&quot;" in text and "<b>spring" not in text
    assert "the &lt;input&gt; force" in text


def test_summary_holds_parameters_units_and_provenance(small_report):
    _, out, _ = small_report
    text = out.read_text()
    rows = re.findall(r"<tr><td>([^<]*)</td><td>([^<]*)</td><td class=\"num\">([^<]*)</td><td>([^<]*)</td><td>([^<]*)</td></tr>",
                      text)
    table = {r[0]: r[1:] for r in rows}
    assert table["m"] == (f"{M} kg", "2", "kg", "assumed: the moving mass")
    assert table["A_p"][2:] == ("m^2", "assumed: piston area")
    assert float(table["k"][1]) == K and table["k"][2] == "N/m"
    assert table["fluid.density"][3] == "oil"
    assert table["pump.flow"][2:] == ("m^3/s", "assumed")
    assert table["line.n_segments"][0] == "2"
    assert "Provenance: &quot;assumed&quot; = chosen for the test." in text      # the table's header comment
    for name, typ in (("mass", "translational.Mass"), ("cyl", "hydraulic.Cylinder"), ("tank", "hydraulic.Tank")):
        assert f"<tr><td>{name}</td><td>{typ}</td>" in text


def test_modal_table_against_closed_form(small_report):
    """The one mechanical mode of the mass on its spring (the cylinder is hydraulics: not in M, K)."""
    _, out, _ = small_report
    text = out.read_text()
    m = re.search(r'<tr><td class="num">1</td><td class="num">([^<]*)</td>', text)
    assert m, "no modal row"
    assert float(m.group(1)) == pytest.approx(math.sqrt(K / M) / (2 * math.pi), rel=1e-5)


def test_roots_table_matches_roots_command(small_report, run_cli):
    model, out, _ = small_report
    text = out.read_text()
    sec = text.split('id="roots"', 1)[1].split("</section>", 1)[0]
    ref = run_cli.json("roots", model, *RECT, "--pairs", "--json")
    count = re.search(r"Certified count \(argument principle\): <b>(\d+)</b>", sec)
    assert count and int(count.group(1)) == ref["count"] > 0
    rows = re.findall(r'<tr><td class="num">\d+</td><td class="num">([^<]*)</td><td class="num">([^<]*)</td>', sec)
    key = lambda z: (z.imag, z.real)          # noqa: E731
    got = sorted((complex(float(a), float(b)) for a, b in rows), key=key)
    want = sorted((complex(r["re"], r["im"]) for r in ref["roots"] if r["im"] >= 0), key=key)
    assert len(got) == len(want)
    assert np.allclose(got, want, rtol=1e-5, atol=1e-6 * max(abs(w) for w in want))


def test_mechanical_model_skips_roots(tmp_path, run_cli, write_model):
    model = write_model(MECHANICAL)
    out = tmp_path / "mech.html"
    res = run_cli.json("report", model, "--out", out, "--json", "--quiet")
    status = {s["key"]: s for s in res["sections"]}
    assert status["roots"]["status"] == "skipped" and "purely mechanical" in status["roots"]["note"]
    assert status["time"]["status"] == "skipped" and "--scenario" in status["time"]["note"]
    assert status["modal"]["status"] == "ok"
    assert "purely mechanical" in out.read_text()


def test_frf_of_mass_spring_damper_against_closed_form(tmp_path, run_cli, write_model):
    """The report's FRF of the oscillator, push.F -> mass (the defaults: the first source, the first DOF):
    its printed peak against H = 1/(k - m w^2 + j d w) at the printed frequency."""
    model = write_model(MECHANICAL)
    out = tmp_path / "mech.html"
    res = run_cli.json("report", model, "--out", out, "--json", "--quiet", "--frf-freq", "1:100:401")
    assert {s["key"]: s["status"] for s in res["sections"]}["frf"] == "ok", res
    text = out.read_text()
    assert "<code>push.F</code> [N] to the output <code>mass</code>" in text
    m = re.search(r"Largest magnitude \|H\| = ([^ ]+) at ([^ ]+) Hz", text)
    mag, f = float(m.group(1)), float(m.group(2))
    w = 2 * math.pi * f
    assert mag == pytest.approx(1 / abs(K - M * w * w + 1j * D * w), rel=1e-4)
    f_n = math.sqrt(K / M) / (2 * math.pi)
    assert abs(f - f_n) / f_n < 100 ** (1 / 400) - 1 + 1e-3        # the grid point next to the resonance


TABLE_MODEL = """
[model]
name = "tab"
[components.pin]
type = "rotational.Inertia"
J = "1e-4 kg*m^2"
[components.shaft]
type = "rotational.Spring"
k = "100 N*m/rad"
[components.g]
type = "rotational.Fixed"
[components.gear]
type = "transformers.VariableRackPinion"
ratio = { x = [-0.06, 0.0, 0.06], y = [0.008, 0.006, 0.008], interpolation = "pchip" }
[components.rack]
type = "translational.Mass"
m = "2 kg"
[[connections]]
ports = ["g.flange", "shaft.a"]
[[connections]]
ports = ["shaft.b", "pin.flange", "gear.pinion"]
[[connections]]
ports = ["gear.rack", "rack.flange"]
"""


def test_lookup_tables_listed_and_drawn(tmp_path, run_cli, write_model):
    """A model with a lookup table: the summary lists it (points, range, interpolation) and draws it."""
    model = write_model(TABLE_MODEL)
    out = tmp_path / "tab.html"
    run_cli.json("report", model, "--out", out, "--json", "--quiet")
    text = out.read_text()
    assert "<h3>Lookup tables</h3>" in text and "gear.ratio" in text
    assert "3 points in [-0.06, 0.06] m" in text and "pchip / hold" in text
    tables = text[text.index("<h3>Lookup tables</h3>"):]
    assert "data:image/png;base64," in tables[: tables.index("</figure>")]


def test_bad_input(tmp_path, run_cli, write_model):
    model = write_model(MECHANICAL)
    err = run_cli.error("report", model, "--out", tmp_path / "r.html", "--scenario", "nope")
    assert "unknown scenario 'nope'" in err and "--scenario" in err
    err = run_cli.error("report", model, "--out", tmp_path / "r.pdf")
    assert "--out" in err and "html" in err
    err = run_cli.error("report", model, "--out", tmp_path / "r.html", "--frf-freq", "10:1:5")
    assert "--frf-freq" in err
    err = run_cli.error("report", model, "--out", tmp_path / "r.html", "--re", "1", "-1")
    assert "--re" in err
    assert not (tmp_path / "r.html").exists()


# ------------------------------------------------------------------------------ the page in a browser
def _browser():
    """playwright's sync API, or a skip (locally) / a failure (HPSNET_REQUIRE_BROWSER=1) naming what is missing."""
    missing = None
    if not os.path.exists(CHROMIUM):
        missing = f"no Chromium at {CHROMIUM}"
    else:
        try:
            from playwright.sync_api import sync_playwright
        except ImportError:
            missing = "playwright is not installed"
    if missing:
        if os.environ.get("HPSNET_REQUIRE_BROWSER") == "1":
            pytest.fail(f"HPSNET_REQUIRE_BROWSER=1 but {missing}")
        pytest.skip(missing)
    return sync_playwright


def load_in_browser(page_path: Path, shot: Path) -> dict:
    """Load ``page_path`` (file:// URL) in headless Chromium with a fresh profile; the console errors,
    the failed and the external requests, every image's natural size, and a full-page screenshot."""
    import tempfile

    sync_playwright = _browser()
    out = {"console": [], "failed": [], "external": [], "page_errors": []}
    with tempfile.TemporaryDirectory(prefix="hpsnet-chromium-") as profile, sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True, args=BROWSER_ARGS,
                                                   viewport={"width": 1280, "height": 900})
        try:
            page = ctx.new_page()
            page.on("console", lambda m: out["console"].append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: out["page_errors"].append(str(e)))
            page.on("requestfailed", lambda r: out["failed"].append(r.url))
            page.on("request", lambda r: None if r.url.startswith(("data:", "file:")) else out["external"].append(r.url))
            page.goto(page_path.resolve().as_uri(), wait_until="load")
            out["images"] = page.evaluate(
                "Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight])")
            out["title"] = page.title()
            page.screenshot(path=str(shot), full_page=True)
            boxes = page.evaluate("Array.from(document.images).map(i => {const r = i.getBoundingClientRect();"
                                  " return [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height]})")
            out["boxes"] = boxes
        finally:
            ctx.close()
    return out


def _check_page(res, shot: Path, n_images: int) -> None:
    from PIL import Image

    assert res["console"] == [] and res["page_errors"] == [], res
    assert res["failed"] == [] and res["external"] == [], res
    assert len(res["images"]) == n_images
    assert all(ok and w > 0 and h > 0 for ok, w, h in res["images"]), res["images"]
    img = np.asarray(Image.open(shot).convert("L"), float)
    assert img.shape[1] >= 1000 and img.shape[0] > 2000            # the whole page, not one screen
    assert img.std() > 20, img.std()                                 # not blank
    # each plot as drawn on the page has contrast (an image that failed to paint is uniform)
    for x, y, w, h in res["boxes"]:
        x0, y0 = int(x), int(y)
        region = img[y0:y0 + int(h), x0:x0 + int(w)]
        assert region.size and region.std() > 10, (x, y, w, h, region.std() if region.size else None)


def test_small_report_in_browser(small_report, tmp_path):
    _, out, _ = small_report
    shot = tmp_path / "small.png"
    res = load_in_browser(out, shot)
    assert res["title"] == "hpsnet report: small <coupled> & $test$"      # the escaped title reads as written
    _check_page(res, shot, 4)


def test_hps_typical_report_in_browser(hps_typical, tmp_path, run_cli):
    out = tmp_path / "hps_typical.html"
    res = run_cli.json("report", hps_typical, "--out", out, "--json", "--quiet")
    status = {s["key"]: s["status"] for s in res["sections"]}
    assert status["summary"] == status["modal"] == status["roots"] == "ok", res
    text = out.read_text()
    assert "calibrated: pinion + valve rotor" in text                 # a provenance comment
    assert text.count("<tr><td class=\"num\">") >= 12 + 14              # 12 modes, 14 roots in the default rectangle
    shot = tmp_path / "hps_typical.png"
    page = load_in_browser(out, shot)
    _check_page(page, shot, 3)
