"""The library layer stays pure: importing planner loads neither the web stack nor viser."""

from __future__ import annotations

import subprocess
import sys


def test_importing_planner_loads_neither_fastapi_nor_viser():
    code = (
        "import sys, planner, planner.registry; planner.default_registry();"
        "web = ('fastapi', 'viser', 'uvicorn', 'starlette', 'app');"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in web);"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
