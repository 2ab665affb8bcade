"""Benchmark of the full aeroelastic rotor: wall seconds per simulated second (JSON on stdout).

Default 4-blade elastic Bo-105 rotor (3 flap + 2 lag + 1 torsion modes per blade, 5 deg azimuth step,
Pitt-Peters inflow) trimmed in forward flight (80 kn, shaft -5 deg, C_T = 0.0049), then:

- ``march_s_per_sim_s``: one compiled batch call marching 1 simulated second (median of ``--repeat``
  runs; compile excluded);
- ``step_200hz_s_per_sim_s``: the same second through the contract ``step(hub, controls, 0.005)``
  (200 calls with 3 sub-steps each: the cost when flying in the loop);
- ``cold_start_s``: a fresh Python process (warm on-disk numba cache) that imports the model, builds
  the rotor and marches one step, timed from inside (imports included) and as a whole process.

Usage: ``python -m tools.bench_rotor [--repeat 5]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time

COLD = r"""
import time
t0 = time.perf_counter()
import math
from sim.rotor.aeroelastic.rotor import AeroelasticRotor
from sim.rotor.contract import steady_hub_motion, RotorControls
r = AeroelasticRotor()
r.march(steady_hub_motion(0.0, 0.0), RotorControls(0.2, 0.0, 0.0, r.model.omega), 1)
print(time.perf_counter() - t0)
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    from sim.conventions import kn_to_m_s
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.aeroelastic.trim import trim_rotor
    from sim.rotor.contract import steady_hub_motion

    rot = AeroelasticRotor()
    hub = steady_hub_motion(kn_to_m_s(80.0), math.radians(-5.0))
    R, om = rot.model.radius, rot.model.omega
    t0 = time.perf_counter()
    tr = trim_rotor(rot, hub, 0.0049 * hub.rho * math.pi * R * R * (om * R) ** 2)
    trim_wall = time.perf_counter() - t0
    c = tr.controls
    dt = rot.dpsi / om
    n = int(math.ceil(1.0 / dt))
    state = rot.get_state()
    march = []
    for _ in range(args.repeat):
        rot.set_state(state)
        t0 = time.perf_counter()
        rot.march(hub, c, n)
        march.append((time.perf_counter() - t0) / (n * dt))
    step = []
    for _ in range(args.repeat):
        rot.set_state(state)
        t0 = time.perf_counter()
        for _ in range(200):
            rot.step(hub, c, 0.005)
        step.append(time.perf_counter() - t0)
    env = dict(os.environ)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    subprocess.run([sys.executable, "-c", COLD], env=env, check=True, capture_output=True)  # warm the cache
    inner, whole = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, "-c", COLD], env=env, check=True, capture_output=True, text=True)
        whole.append(time.perf_counter() - t0)
        inner.append(float(p.stdout.strip().splitlines()[-1]))
    out = {
        "benchmark": "aeroelastic rotor, 80 kn trimmed, 4 blades x 6 modes, dpsi 5 deg",
        "march_s_per_sim_s": statistics.median(march),
        "march_runs": march,
        "step_200hz_s_per_sim_s": statistics.median(step),
        "steps_per_sim_s": n,
        "us_per_step": statistics.median(march) * dt * 1e6,
        "trim_wall_s": trim_wall,
        "trim_iterations": tr.iterations,
        "cold_start_s": statistics.median(inner),
        "cold_start_process_s": statistics.median(whole),
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
