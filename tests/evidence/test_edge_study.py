"""scripts/edge_study.py: which base positions are off the height field, and by which side."""
import numpy as np
from conftest import ROOT, load_module


def _load():
    return load_module(ROOT / "scripts" / "edge_study.py")


def test_off_terrain_and_side_classify_positions_against_the_extent():
    es = _load()
    extent = (-5.0, 85.0, -5.0, 37.0)  # the grid before legged_gym's: 10 x 4 tiles of 8 m and a 5 m border
    xyz = np.array([[0.0, 0.0, 0.5],      # on it
                    [85.0, 37.0, 0.5],    # on its corner: still on it
                    [85.1, 10.0, 0.5],    # past the far row's edge
                    [-5.2, 10.0, 0.5],    # past the first row's edge
                    [40.0, -6.0, -30.0],  # off a side column, falling
                    [40.0, 37.5, 0.5],    # off the other side
                    [40.0, 10.0, -3.0]])  # on the xy extent but 3 m below the floor
    off = es.off_terrain(xyz, extent, z_floor=-2.0)
    assert off.tolist() == [False, False, True, True, True, True, True]
    sides = [es.SIDES[i] for i in es.side(xyz[off], extent)]
    assert sides == ["x+", "x-", "y-", "y+", "below"]
    # the axis it overshoots most decides a corner
    assert es.SIDES[es.side([[90.0, 38.0, 0.0]], extent)[0]] == "x+"


def test_every_policy_is_checked_before_any_is_studied(tmp_path, capsys, monkeypatch):
    es = _load()
    first = tmp_path / "policy.pt"
    first.write_bytes(b"")
    studied = []
    monkeypatch.setattr(es, "study", lambda path, *a: studied.append(path))
    try:
        es.main([str(first), str(tmp_path / "missing.pt")])
    except SystemExit as e:
        assert e.code == 2
    else:
        raise AssertionError("a missing second policy must exit non-zero")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "POLICY" in err[0] and "missing.pt" in err[0]
    assert studied == []


def test_the_new_grid_replaces_only_the_grid_a_policy_recorded():
    from ecim_ref import config as C
    es = _load()
    old = {"terrain": "rough", "env": {"num_rows": 10, "push_robots": True}}  # written before the grid: no border
    new = es.on_grid(old, "new")["env"]
    assert {k: new[k] for k in C.PRE_GRID} == {k: getattr(C.EnvConfig(), k) for k in C.PRE_GRID}
    assert new["push_robots"] is True and new["num_rows"] == 10
    assert "border" not in old["env"]  # the policy's own dict is left alone
    assert es.on_grid(old, "own") is old
