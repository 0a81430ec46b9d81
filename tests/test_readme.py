"""The README's Python code runs as written (so that it cannot rot): every ```python block of
README.md, in order, in a fresh namespace, in a temporary folder (the blocks write figures)."""

import re
from pathlib import Path

import matplotlib
import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```$", README.read_text(encoding="utf-8"), flags=re.MULTILINE | re.DOTALL)


def test_readme_has_python_blocks():
    assert len(BLOCKS) >= 2, "the README's Python section walks the design loop and a controller of one's own"


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_block_runs(index, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    backend = matplotlib.get_backend()
    exec(compile(BLOCKS[index], f"README.md python block {index + 1}", "exec"), {"__name__": "__readme__"})
    assert matplotlib.get_backend() == backend  # the README's plots leave the backend alone
    matplotlib.pyplot.close("all")
