"""One default main-rotor model (sim.rotor.DEFAULT_ROTOR, the ROM) for the library and every command.

Regression: ``sim.loop.Flight`` (and so ``sim.loop.fly``) defaulted to the full aeroelastic rotor while
``helisim fly`` defaulted to the ROM.
"""

import argparse
import importlib
import json

import pytest

from sim.cli import VERBS, main
from sim.scenario import load_scenario, scenarios_dir


@pytest.fixture(scope="module")
def hover():
    sc = load_scenario(scenarios_dir() / "hover.toml")
    assert sc.rotor is None  # the scenario leaves the choice to the default
    return sc


def test_the_library_flies_the_rom_by_default(hover):
    from sim.loop import Flight, fly
    from sim.rotor.rom import RomRotor

    f = Flight(hover, duration=0.02)
    assert f.rotor_kind == "rom" and isinstance(f.rotor, RomRotor)
    assert fly(hover, duration=0.02).summary["rotor"] == "rom"


def test_the_library_and_helisim_fly_agree(hover, tmp_path, capsys):
    from sim.rotor import DEFAULT_ROTOR

    out = tmp_path / "run"
    assert main(["fly", str(scenarios_dir() / "hover.toml"), "--duration-s", "0.02", "--out", str(out),
                 "--json", "--no-progress"]) == 0
    assert json.loads(capsys.readouterr().out)["rotor"] == DEFAULT_ROTOR == "rom"


@pytest.mark.parametrize("verb", ["trim", "trim-sweep", "linearize", "fly"])
def test_every_rotor_option_defaults_to_the_one_default(verb):
    from sim.rotor import DEFAULT_ROTOR, ROTOR_MODELS

    p = argparse.ArgumentParser()
    importlib.import_module(VERBS[verb][0]).add_arguments(p)
    rotor = next(a for a in p._actions if a.dest == "rotor")
    assert tuple(rotor.choices) == ROTOR_MODELS
    # fly: None = the scenario's rotor key, else the library's default (resolved by sim.loop.Flight)
    assert p.get_default("rotor") == (None if verb == "fly" else DEFAULT_ROTOR)
