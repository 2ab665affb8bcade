"""``helisim compare``: runs of ``helisim fly`` and of a campaign overlaid in one Rerun recording, one root
per run, read back from the .rrd (rerun's own reader)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rerun.chunk import RrdReader

from sim.cli import main
from sim.commands.compare import run_dirs, run_names
from sim.io.record import read_npz


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    d = tmp_path_factory.mktemp("fly")
    for name, dt in (("a", "0.005"), ("b", "0.01")):
        assert main(["fly", "--rotor", "rom", "--duration-s", "1.0", "--dt", dt, "--out", str(d / name),
                     "--no-progress"]) == 0
    return d


def test_two_fly_outputs_in_one_recording(flown, tmp_path, capsys):
    rrd = tmp_path / "cmp.rrd"
    assert main(["compare", str(flown / "a"), str(flown / "b"), "--rerun", str(rrd),
                 "--decimation", "2"]) == 0
    assert "2 runs in" in capsys.readouterr().out
    reader = RrdReader(str(rrd))
    assert len(reader.blueprints()) == 1
    entities = {c.entity_path for c in reader.stream().collect().stream().to_chunks()}
    for root in ("/a", "/b"):
        assert f"{root}/telemetry/flight/altitude" in entities
    # the altitude of run a, every second row, as it was recorded
    alt = []
    for c in reader.stream().collect().stream().to_chunks():
        if c.entity_path == "/a/telemetry/flight/altitude":
            b = c.to_record_batch()
            if "Scalars:scalars" in b.schema.names:
                alt += [v[0] for v in b.column("Scalars:scalars").to_pylist()]
    rec = read_npz(flown / "a" / "history.npz")
    np.testing.assert_array_equal(np.sort(alt), np.sort(rec["alt"][::2]))


def test_campaign_directories_and_names(tmp_path):
    camp = tmp_path / "c1"
    for c in ("c1", "c2"):  # two "campaigns" with the same run ids
        for rid in ("r0000", "r0001"):
            d = tmp_path / c / "runs" / rid
            d.mkdir(parents=True)
            (d / "history.npz").write_bytes(b"")
        (tmp_path / c / "campaign.json").write_text(json.dumps({"runs": 2}))
    dirs = run_dirs([camp])
    assert [d.name for d in dirs] == ["r0000", "r0001"]
    assert [d.name for d in run_dirs([camp], ["r0001"])] == ["r0001"]
    with pytest.raises(ValueError, match=r"--runs 'r0009': no such run"):
        run_dirs([camp], ["r0009"])
    both = run_dirs([camp, tmp_path / "c2"], ["r0000"])
    assert run_names(both) == ["c1_r0000", "c2_r0000"]
    assert run_names(both, ["light", "heavy"]) == ["light", "heavy"]
    with pytest.raises(ValueError, match=r"--names: 'a/b': only letters"):
        run_names(both, ["a/b", "c"])
    with pytest.raises(FileNotFoundError, match="no such directory"):
        run_dirs([tmp_path / "nowhere"])


def test_a_directory_without_history_is_named(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["compare", str(tmp_path / "empty"), "--rerun", str(tmp_path / "x.rrd")]) == 2
    assert "no history.npz" in capsys.readouterr().err
