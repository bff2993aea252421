"""The Khronos glTF-Validator (npm ``gltf-validator``) run through node, for the tests.

``.ci/run`` installs it under ``.node/`` of the checkout; ``GLTF_VALIDATOR_MODULES`` may name another
``node_modules`` folder. Where node or the package is absent, the tests that need it skip and say why.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tests" / "tools" / "validate_gltf.js"


def _modules() -> Path:
    return Path(os.environ.get("GLTF_VALIDATOR_MODULES", ROOT / ".node" / "node_modules"))


def validate(path: Path) -> dict[str, Any]:
    """The validator's report of ``path`` (skips the test where the validator cannot run)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip("needs node for the Khronos glTF-Validator (absent here; .ci/run installs it with apt)")
    modules = _modules()
    if not (modules / "gltf-validator").is_dir():
        pytest.skip(f"needs the npm package gltf-validator in {modules} (.ci/run installs it there)")
    proc = subprocess.run(
        [node, str(SCRIPT), str(modules), str(path)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    report: dict[str, Any] = json.loads(proc.stdout)
    return report


def problems(report: dict[str, Any]) -> list[str]:
    """Every error and warning of a report, one line each (empty when the file is clean)."""
    return [
        f"{m['code']} {m.get('pointer', '')}: {m['message']}"
        for m in report["issues"]["messages"]
        if m["severity"] <= 1
    ]
