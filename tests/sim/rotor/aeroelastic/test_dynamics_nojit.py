"""The kernel source run as plain Python (NUMBA_DISABLE_JIT=1, in a subprocess) gives the compiled
kernel's results: coverage sees the kernel and the compiled code is the code we read."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[4]

SCRIPT = r"""
import json, math, numpy as np
from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.rotor.contract import steady_hub_motion, RotorControls
rot = AeroelasticRotor()
rot.reset()
res = rot.march(steady_hub_motion(30.0, -0.05), RotorControls(0.2, -0.03, 0.01, rot.model.omega), 3)
print(json.dumps({"y": rot.y.tolist(), "hub": res.hub.tolist(), "root": res.root.tolist()}))
"""


def run(env_extra):
    env = dict(os.environ, PYTHONPATH=str(ROOT), **env_extra)
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, check=True,
                       cwd=ROOT, timeout=600)
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_pure_python_kernel_matches_compiled():
    a = run({"NUMBA_DISABLE_JIT": "1"})
    b = run({})
    for k in ("y", "hub", "root"):
        np.testing.assert_allclose(np.array(a[k]), np.array(b[k]), rtol=1e-10, atol=1e-9)
