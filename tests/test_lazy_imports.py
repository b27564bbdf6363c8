"""Heavy modules load only where they are needed: `choreo --help` and the renderer start fast.

Behaviour, not timing: which modules a fresh interpreter has imported after a command's entry point.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "librosa", "numba", "scipy", "scipy.signal", "cv2", "matplotlib")


def _imported_after(code: str) -> dict:
    probe = code + "\nimport json, sys\nprint(json.dumps(sorted(m for m in %r if m in sys.modules)))\n" % (HEAVY,)
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    return {"heavy": json.loads(lines[-1]), "output": "\n".join(lines[:-1])}


@pytest.mark.parametrize("argv", [["--help"], ["generate", "--help"], ["render", "--help"], ["--version"]])
def test_help_imports_nothing_heavy(argv):
    code = (
        "import sys, runpy\n"
        f"sys.argv = ['choreo', *{argv!r}]\n"
        "try:\n    runpy.run_module('choreo.cli', run_name='__main__')\nexcept SystemExit as e:\n    assert e.code in (0, None), e.code\n"
    )
    got = _imported_after(code)
    assert got["heavy"] == []
    assert "choreo" in got["output"]


def test_the_renderer_and_the_feature_module_do_not_import_torch_or_librosa():
    got = _imported_after("import choreo.video, choreo.audio.features, choreo.audio.beats")
    assert not {"torch", "librosa", "scipy.signal"} & set(got["heavy"])  # (numba imports bare scipy)
