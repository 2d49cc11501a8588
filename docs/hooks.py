"""MkDocs hook: render the committed notebooks from ``notebooks/`` without copying them into ``docs/``.

The notebooks live beside the code they exercise (``notebooks/``, run by
``tests/test_notebooks.py``), outside the documentation folder. This hook adds
them, and ``notebooks/README.md`` as the section's index, to the site's files
before mkdocs-jupyter converts the notebooks (it runs first), so the site shows
the committed outputs and nothing is duplicated or executed at build time.
"""

from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


@event_priority(100)
def on_files(files, config):
    """Add ``notebooks/*.ipynb`` and ``notebooks/README.md`` under the site path ``notebooks/``."""
    for source in [NOTEBOOKS / "README.md", *sorted(NOTEBOOKS.glob("*.ipynb"))]:
        files.append(File(f"notebooks/{source.name}", str(NOTEBOOKS.parent), config["site_dir"],
                          config["use_directory_urls"]))
    return files
