"""Benchmark of the Python-side per-run and per-frame costs of scenarios, schedules, the pilot model and
records. Prints JSON. Run from the repo root: ``python -m tools.bench_pilot``.

- ``autopilot_step_us``: one :meth:`sim.pilot.Autopilot.step` (hover hold, 4 outer loops) [us]
- ``parse_ms``: load and validate every shipped scenario [ms per file]
- ``precompute_ms``: schedules of the 40 kn lateral-cyclic run into (n, 4) arrays [ms]
- ``write_npz_ms`` / ``write_csv_ms`` / ``read_npz_ms``: a 70 s, 200 Hz record of the vehicle schema [ms]
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np

from tools.benchlib import best_of as _best


def main() -> int:
    from sim.conventions import euler_to_quat
    from sim.io.frame import vehicle_schema
    from sim.io.record import read_npz, write_csv, write_npz
    from sim.pilot import Autopilot, Phase, Target, default_gains
    from sim.scenario import load_scenario, scenarios_dir, shipped_scenarios

    out: dict[str, float | int | str] = {}
    ph = Phase(0.0, "hover", tuple(Target(q) for q in ("speed", "lateral_speed", "altitude", "heading")))
    ap = Autopilot(default_gains(), [ph], [0.0, 0.0, 0.5, 0.0], altitude0=100.0)
    x = np.zeros(13)
    x[6:10] = euler_to_quat(0.01, 0.02, 0.3)
    ap.reset(x)
    n = 5000

    def steps():
        for i in range(n):
            ap.step(i * 0.005, x, 0.005)

    out["autopilot_step_us"] = _best(steps) / n * 1e6
    files = shipped_scenarios()
    out["parse_ms"] = _best(lambda: [load_scenario(p) for p in files]) / len(files) * 1e3
    sc = load_scenario(scenarios_dir() / "lateral_cyclic_40kn.toml")
    out["precompute_ms"] = _best(sc.input_plan) * 1e3
    out["precompute_frames"] = len(sc.frame_times())
    schema = vehicle_schema()
    rows = np.random.default_rng(0).standard_normal((14001, len(schema)))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d)
        out["write_npz_ms"] = _best(lambda: write_npz(p / "h.npz", schema.names, schema.units, rows)) * 1e3
        out["write_csv_ms"] = _best(lambda: write_csv(p / "h.csv", schema.names, schema.units, rows), 1) * 1e3
        out["read_npz_ms"] = _best(lambda: read_npz(p / "h.npz")) * 1e3
        out["record_rows"], out["record_channels"] = rows.shape
    print(json.dumps({k: (round(v, 3) if isinstance(v, float) else v) for k, v in out.items()}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
