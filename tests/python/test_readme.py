"""The README's Python blocks run as printed: each ```python block, in order, in a fresh interpreter
whose working folder sits beside ../shared as the repository does (so its relative paths hold)."""
import os
import pathlib
import re
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared"


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_the_readme_has_python_blocks():
    blocks = python_blocks((ROOT / "README.md").read_text())
    assert blocks and all("import linktrack" in b for b in blocks)
    assert python_blocks("```python\nx = 1\n```\n") == ["x = 1\n"]


@pytest.mark.skipif(not (SHARED / "data" / "sample-snake8").is_dir(), reason="../shared is absent")
@pytest.mark.parametrize("index", range(len(python_blocks((ROOT / "README.md").read_text()))))
def test_readme_python_block_runs_as_printed(index, tmp_path):
    block = python_blocks((ROOT / "README.md").read_text())[index]
    work = tmp_path / "work"
    work.mkdir()
    (tmp_path / "shared").symlink_to(SHARED)
    p = subprocess.run([sys.executable, "-c", block], cwd=work, capture_output=True, text=True, timeout=300,
                       env={**os.environ, "PYTHONWARNINGS": "error::DeprecationWarning:linktrack"})
    assert p.returncode == 0, f"README block {index} failed:\n{p.stderr[-3000:]}"
