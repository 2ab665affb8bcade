"""The ROM's air-density handling against the full rotor, at the first frame of two validate-db flights.

``python -m tools.density_check [DB] [--replay]`` prints JSON (what the density correction of
``sim.core.rom_step`` is for; ``docs/model-notes.md``, air density):

* ``steady``: per scenario (``decelerated_descent``, 1000 m; ``lateral_cyclic_40kn``, 300 m), the hub
  motion and pitches of the first frame flown with the ROM; the periodic mean hub loads of the full
  rotor, of the ROM and of the ROM with its density correction zeroed (the scaling alone), minus the full
  rotor's, at the flight's air density and at the database's;
* ``rate_derivatives``: at the same point of ``lateral_cyclic_40kn``, the full rotor's steady hub-load
  derivatives with respect to the hub rates p, q, r (differences of 0.02 rad/s) at the flight's density
  minus the scaling's prediction from those at the database's (sigma times them): what the correction's
  rate columns are for;
* ``replay`` (with ``--replay``): part (c) of validate-db (the 35 s lateral-cyclic flight's hub motion and
  pitches prescribed to both rotors), NRMSE of the low-passed hub loads at the flight's density with and
  without the correction, and with both rotors at the database's density.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path

import numpy as np

from tools.validate_db import SCENARIOS, RecordingRotor, compare_loads, open_database

RATE_STEP = 0.02  # [rad/s]


def _first_frame(ctx, scenario, duration):
    from sim.loop import Flight
    from sim.scenario import load_scenario

    rec = RecordingRotor(ctx.rom())
    sc = load_scenario(SCENARIOS / f"{scenario}.toml")
    fl = Flight(sc, rotor="rom", rotor_model=rec, duration=duration)
    rec.start()
    fl.run()
    rec.recording = False
    return rec


def _plain_rom(ctx, tmp):
    """The ROM on a copy of the database with the density correction zeroed (the scaling alone)."""
    from rotor_db.store import RotorDatabase
    from sim.rotor.rom import RomRotor

    db = RotorDatabase.load(ctx.path)
    p = Path(tmp) / "no_density_correction.npz"
    dataclasses.replace(db, coefs=dataclasses.replace(db.coefs, f0_rho=None, A0_rho=None)).save(p)
    return RomRotor(p, config=ctx.aircraft), p


def run(db_path=None, replay: bool = False) -> dict:
    from sim.loop import make_rotor

    ctx = open_database(db_path or "rotor_db/data/bo105_default.npz")
    full = make_rotor("full", ctx.aircraft)
    rho_db = ctx.rom().rho_db
    out = {"database": str(ctx.path), "rho_db_kg_m3": rho_db, "steady": {}}
    with tempfile.TemporaryDirectory() as tmp:
        plain, plain_path = _plain_rom(ctx, tmp)
        recs = {}
        for sc in ("decelerated_descent", "lateral_cyclic_40kn"):
            rec = recs[sc] = _first_frame(ctx, sc, 35.0 if (replay and sc == "lateral_cyclic_40kn") else 0.1)
            h, c = rec.hubs[0], rec.controls[0]
            row = {"rho_kg_m3": float(h.rho)}
            for tag, rho in (("flight_density", h.rho), ("database_density", rho_db)):
                hh = h._replace(rho=rho)
                full.reset()
                f = np.asarray(full.periodic_mean(hh, c), float)
                rom = ctx.rom()
                row[tag] = {"full": f.tolist(),
                            "rom_minus_full": (rom.periodic_mean(hh, c) - f).tolist(),
                            "scaling_only_minus_full": (plain.periodic_mean(hh, c) - f).tolist()}
            out["steady"][sc] = row
        h, c = recs["lateral_cyclic_40kn"].hubs[0], recs["lateral_cyclic_40kn"].controls[0]
        D = {}
        for tag, rho in (("flight", h.rho), ("db", rho_db)):
            hh = h._replace(rho=rho)
            full.reset()
            base = np.asarray(full.periodic_mean(hh, c), float)
            cols = []
            for k in range(3):
                om = np.array(hh.omega_b, float)
                om[k] += RATE_STEP
                cols.append((np.asarray(full.periodic_mean(hh._replace(omega_b=om), c), float) - base)
                            / RATE_STEP)
            D[tag] = np.array(cols).T  # (6 loads, 3 rates)
        out["rate_derivatives"] = {
            "rho_kg_m3": float(h.rho),
            "full_at_flight_density": D["flight"].tolist(),
            "full_minus_scaled_from_database_density": (D["flight"] - h.rho / rho_db * D["db"]).tolist(),
            "rows": "X Y Z L M N", "columns": "p q r", "unit": "N or N m per rad/s"}
        if replay:
            rec = recs["lateral_cyclic_40kn"]
            dt = rec.dts[0]

            def full_loads(hubs):
                full.reset()
                full.periodic_mean(hubs[0], rec.controls[0])
                return np.array([full.step(x, y, dt) for x, y in zip(hubs, rec.controls, strict=True)])

            res = {}
            fl = full_loads(rec.hubs)
            res["flight_density"] = compare_loads(ctx, rec.hubs, rec.controls, fl, dt)["nrmse"]
            hubs_db = [x._replace(rho=rho_db) for x in rec.hubs]
            fl_db = full_loads(hubs_db)
            res["database_density"] = compare_loads(ctx, hubs_db, rec.controls, fl_db, dt)["nrmse"]
            ctx.rom = lambda: make_rotor("rom", ctx.aircraft, database=plain_path)  # this instance only
            res["flight_density_scaling_only"] = compare_loads(ctx, rec.hubs, rec.controls, fl,
                                                               dt)["nrmse"]
            out["replay_lateral_cyclic_nrmse"] = res
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.density_check", description=__doc__.split("\n")[0])
    ap.add_argument("db", nargs="?", default=None)
    ap.add_argument("--replay", action="store_true", help="also replay part (c) at both densities (~1 min)")
    a = ap.parse_args(argv)
    print(json.dumps(run(a.db, a.replay), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
