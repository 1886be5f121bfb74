"""The README's quick start runs as written.

The lead keeps the quick start in README.md between the markers
``<!-- quickstart -->`` and ``<!-- /quickstart -->`` as one fenced
```` ```python ```` block.  Missing markers or block fail the test (they are
part of the contract, not optional)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
_BLOCK = re.compile(r"<!--\s*quickstart\s*-->(?P<body>.*?)<!--\s*/quickstart\s*-->", re.S)
_FENCE = re.compile(r"```python[^\n]*\n(?P<code>.*?)```", re.S)


def quickstart_code(text: str) -> str:
    """The python code of the quick-start block (AssertionError when absent)."""
    m = _BLOCK.search(text)
    assert m, "README.md has no <!-- quickstart --> ... <!-- /quickstart --> block"
    blocks = _FENCE.findall(m.group("body"))
    assert len(blocks) == 1, f"the quick-start block must hold exactly one ```python fence, found {len(blocks)}"
    code = blocks[0]
    assert code.strip(), "the quick-start python block is empty"
    return code


def test_extractor():
    text = "x\n<!-- quickstart -->\nintro\n```python\nprint(1)\n```\n<!-- /quickstart -->\n"
    assert quickstart_code(text) == "print(1)\n"
    with pytest.raises(AssertionError, match="no <!-- quickstart -->"):
        quickstart_code("```python\nprint(1)\n```")
    with pytest.raises(AssertionError, match="exactly one"):
        quickstart_code("<!-- quickstart -->\n```bash\nls\n```\n<!-- /quickstart -->")


@pytest.mark.timeout(180)
def test_readme_quickstart_runs(tmp_path):
    assert README.exists(), "README.md is missing"
    code = quickstart_code(README.read_text(encoding="utf-8"))
    lines = [line for line in code.splitlines() if line.strip()]
    assert len(lines) <= 15, f"the quick start should stay short (about 10 lines), has {len(lines)}"
    script = tmp_path / "quickstart.py"
    script.write_text(code, encoding="utf-8")
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=170)
    assert proc.returncode == 0, f"quick start failed (exit {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
