"""The documentation site builds with ``mkdocs build --strict``: every page, link, anchor and API reference resolves.

The build writes only into a temporary directory (``--site-dir``); mkdocs-jupyter's cache is off in
mkdocs.yml, so nothing is written into the repository. The notebooks are rendered from their committed
outputs, never executed.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytest.importorskip("mkdocs", reason="the docs extra (pip install -e '.[docs]'; the test extra includes it)")


#: where a build could write into the checkout: mkdocs' default site folder, mkdocs-jupyter's cache, and the
#: folders it reads (other tests running beside this one write their own caches elsewhere)
WATCHED = ("site", ".cache", "docs", "notebooks", "mkdocs.yml")


def _tracked_and_untracked_state():
    out = subprocess.run(["git", "status", "--porcelain", "--ignored", "--untracked-files=all", "--", *WATCHED],
                         cwd=ROOT, capture_output=True, text=True)
    return out.stdout if out.returncode == 0 else None


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    site_dir = tmp_path_factory.mktemp("site")
    before = _tracked_and_untracked_state()
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site_dir)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    after = _tracked_and_untracked_state()
    return proc, site_dir, before, after


def test_strict_build_passes(site):
    proc, _, _, _ = site
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    assert "WARNING" not in proc.stderr, proc.stderr[-4000:]


def test_build_writes_nothing_into_the_repository(site):
    _, _, before, after = site
    if before is None:
        pytest.skip("not a git checkout")
    assert after == before
    assert not (ROOT / "site").exists() and not (ROOT / ".cache" / "mkdocs-jupyter").exists()


def test_site_has_the_model_the_api_and_the_notebooks(site):
    proc, site_dir, _, _ = site
    assert proc.returncode == 0
    model = (site_dir / "model" / "index.html").read_text()
    for section in range(1, 10):
        assert f'id="{section}-' in model, f"docs/model.md has no section {section}"
    api = (site_dir / "api" / "rippljax" / "index.html").read_text()
    for name in ("simulate", "observables", "SmoothTracker", "raster"):
        assert f'id="rippljax.{name}"' in api, name
    fitting_api = (site_dir / "api" / "fitting" / "index.html").read_text()
    assert 'id="fitting.fit"' in fitting_api
    notebooks = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    for name in notebooks:
        page = site_dir / "notebooks" / name / "index.html"
        assert page.exists(), name
        assert "jp-OutputArea" in page.read_text() or "output_area" in page.read_text(), f"{name}: no outputs"
