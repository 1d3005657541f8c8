"""The committed gallery and tables are what the scripts wrote, and each claim holds against its measurement.

``docs/gallery.md`` is made by ``bivar gallery docs/`` from the gallery's
record (``docs/gallery/gallery.json``): every caption, command and number in
it comes from there, so the page is regenerated here from the record and
must be the same text. A caption that claims a bound quotes the measurement
beside it; the claim must hold, and the measurement is taken again here (the
two GL renders it compares, at the committed size). Timings are not checked:
this machine is shared and they are noise.
"""
from __future__ import annotations

import json

import pytest
from PIL import Image

from bivar import gallery
from bivar.core.render import image_error

from support import ROOT, SAMPLES

DOCS = ROOT / "docs"
RECORD = DOCS / gallery.GALLERY_DIR / "gallery.json"
# The size the committed pictures may take together (PNG palettes, two small GIFs).
MAX_GALLERY_BYTES = 5_000_000


@pytest.fixture(scope="module")
def record():
    return json.loads(RECORD.read_text(encoding="utf-8"))


def test_gallery_page_is_generated_from_the_record(record):
    assert (DOCS / "gallery.md").read_text(encoding="utf-8") == gallery.index_text(record)


def test_record_has_every_entry_as_defined(record):
    assert [e["name"] for e in record["entries"]] == [e.name for e in gallery.GALLERY]
    for item, written in zip(gallery.GALLERY, record["entries"]):
        assert written["figure"] == item.figure
        assert written["caption"] == gallery._caption(item, written.get("measurement")), item.name
        assert written["command"] == gallery._shell(gallery.render_arguments(
            item, SAMPLES, ROOT / "docs" / gallery.GALLERY_DIR / f"{item.name}.png")).replace(f"{ROOT}/", ""), \
            f"{item.name}: the recorded command is not the entry's (rerun bivar gallery docs/)"
    assert [s["name"] for s in record["strips"]] == [s.name for s in gallery.STRIPS]
    assert record["turntable"] and record["series"] and record["scene"]


def test_every_picture_is_there_wide_and_small(record):
    pictures = [p for e in record["entries"] for p in e["pictures"]]
    pictures += [e["difference"] for e in record["entries"] if "difference" in e]
    pictures += record["scene"]["pictures"] + [record["turntable"]["picture"], record["series"]["picture"]]
    for name in pictures:
        with Image.open(DOCS / name) as image:
            assert image.width >= (300 if name.endswith(".gif") else 1024), name
    total = sum(p.stat().st_size for p in (DOCS / gallery.GALLERY_DIR).iterdir())
    assert total <= MAX_GALLERY_BYTES, f"docs/gallery holds {total:,} bytes"
    assert (DOCS / record["turntable"]["picture"]).stat().st_size <= 600_000
    assert (DOCS / record["series"]["picture"]).stat().st_size <= 600_000


def test_each_claim_holds_against_its_measurement(record):
    claims = [(item, written) for item, written in zip(gallery.GALLERY, record["entries"]) if item.claim]
    assert claims, "Figure 7's caption makes a claim"
    for item, written in claims:
        measured = written["measurement"]
        assert measured["against"] == item.claim.against
        assert measured["max_abs"] <= item.claim.max_abs, (
            f"{item.name}: the caption says within {item.claim.max_abs:g}, {measured['max_abs']:.2e} was measured")
        # A claim far above its measurement says little: keep it within a factor 4 of what is measured.
        assert item.claim.max_abs <= 4 * measured["max_abs"], item.name
        assert f"{measured['max_abs']:.1e}" in written["caption"], item.name


def test_figure_7_measured_again(record):
    """The approx picture against the analytic one, rendered again at the committed size with GL.

    Both are float32 renders of the same views: on another CPU (with or without AVX-512) llvmpipe's
    rounding moves them by about 1e-6, far below the tolerance taken here (1e-4, a tenth of the claim).
    """
    written = next(e for e in record["entries"] if e["name"] == "bluntfin_gaussian_approx")
    item, against = gallery.entry("bluntfin_gaussian_approx"), gallery.entry("bluntfin_gaussian_analytic")
    width, height = written["size"]
    approx = gallery.render_entry(item, SAMPLES, width=width, height=height)[0]
    exact = gallery.render_entry(against, SAMPLES, width=width, height=height)[0]
    error = image_error(approx, exact)
    assert error["max_abs"] <= item.claim.max_abs
    assert abs(error["max_abs"] - written["measurement"]["max_abs"]) <= 1e-4
    assert abs(error["rmse"] - written["measurement"]["rmse"]) <= 1e-5
