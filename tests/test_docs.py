"""The documentation site builds with warnings as errors, and renders in a browser."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest
from conftest import REPO

DOCS = REPO / "docs"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The HTML site built by ``sphinx-build -W -b html docs <tmp>``."""
    pytest.importorskip("sphinx", reason="sphinx is in the test extra: pip install -e '.[test]'")
    pytest.importorskip("myst_parser", reason="myst-parser is in the test extra")
    out = tmp_path_factory.mktemp("docs") / "html"
    run = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b",
                          "html", str(DOCS), str(out)], capture_output=True, text=True)
    assert run.returncode == 0, f"sphinx-build failed:\n{run.stdout}\n{run.stderr}"
    return out


def test_docs_build_without_warnings(site):
    """Every page exists: the API reference from the docstrings, the mathematics, the
    decisions, one tutorial per plugin kind and the benchmark reports."""
    pages = ["index", "api/building", "api/tasks", "api/plugins", "mathematics", "decisions",
             "tutorials/task", "tutorials/scheme", "tutorials/backend",
             "tutorials/filter_profile", "benchmarks/speed", "benchmarks/robustness"]
    for page in pages:
        assert (site / f"{page}.html").is_file(), page
    api = (site / "api" / "building.html").read_text(encoding="utf-8")
    assert 'id="hqp.make_scheme"' in api and "SchemeNotFound" in api  # napoleon's Raises
    speed = (site / "benchmarks" / "speed.html").read_text(encoding="utf-8")
    assert "<table" in speed


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "headless_shell"):
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.mark.parametrize("page", ["index.html", "api/building.html#hqp.make_scheme"])
def test_pages_render_in_headless_chromium(site, page, tmp_path):
    """Headless Chromium renders the page to a screenshot that is not blank."""
    browser = _chromium()
    if browser is None:
        pytest.skip("no chromium binary on PATH (Debian: apt-get install -y chromium)")
    np = pytest.importorskip("numpy")
    image = pytest.importorskip("matplotlib.image")
    shot = tmp_path / "page.png"
    run = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                          "--hide-scrollbars", f"--screenshot={shot}", "--window-size=1200,900",
                          (site / page.split("#")[0]).as_uri() + (
                              "#" + page.split("#")[1] if "#" in page else "")],
                         capture_output=True, text=True, timeout=120)
    assert shot.is_file(), f"chromium wrote no screenshot:\n{run.stderr[-2000:]}"
    pixels = image.imread(shot)[..., :3]
    dark = np.mean(pixels.mean(axis=2) < 0.5)  # text and rules on a light page
    assert pixels.std() > 0.05 and 0.002 < dark < 0.6, (pixels.std(), dark)
