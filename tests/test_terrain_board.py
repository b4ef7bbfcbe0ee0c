"""Terrain boards and seeded rough ground: parsing, seeds, scaling to the robot, the gap below zero."""
import mujoco
import numpy as np
import pytest

from stridelab.cli import main
from stridelab.envs import Simulator, Terrain
from stridelab.models import UserError, load_robot


@pytest.mark.parametrize("text", ["board:x", "board:1.5", "board:1,2", "rough:0.04,0", "rough:-0.01",
                                  "rough:0.04,0.1,2.5", "hills"])
def test_bad_terrain_strings_are_user_errors(text):
    with pytest.raises(UserError):
        Terrain.parse(text)


def test_board_seeds_give_different_boards_and_the_same_seed_the_same():
    a, b, c = Terrain.parse("board:1"), Terrain.parse("board:2"), Terrain.parse("board:1")
    assert np.array_equal(a.grid(), c.grid())
    assert not np.array_equal(a.grid(), b.grid())
    kinds = sorted(s["kind"] for s in a.board_layout())
    assert kinds == ["blocks", "gap", "rough", "rough", "slope", "step"]
    assert Terrain.parse("board", seed=4).label == "board:4" and Terrain.parse("board:7", seed=4).seed == 7


def test_board_heights_scale_with_the_robot_and_the_gap_is_below_the_ground():
    small = Simulator(load_robot("littledog"), terrain="board:3")
    big = Simulator(load_robot("jidog8"), terrain="board:3")
    ratio = big.terrain.grid().max() / small.terrain.grid().max()
    h_small, h_big = (load_robot(n).spec.nominal_base_height for n in ("littledog", "jidog8"))
    assert ratio == pytest.approx(h_big / h_small, rel=1e-6)
    step = [s for s in small.terrain.board_layout() if s["kind"] == "step"][0]
    assert 0.2 * h_small <= step["height"] <= 0.41 * h_small
    gap = [s for s in small.terrain.board_layout() if s["kind"] == "gap"][0]
    x = 0.5 * (gap["gap_x0"] + gap["gap_x1"])
    assert small.terrain.height(x, 0.0) < -0.05
    geom = np.zeros(1, dtype=np.int32)
    dist = mujoco.mj_ray(small.model, small.data, np.array([x, 0.0, 1.0]), np.array([0, 0, -1.0]), None, 1, -1, geom)
    assert 1.0 - dist == pytest.approx(small.terrain.height(x, 0.0), abs=2e-3)


def test_rough_takes_a_seed_and_a_spatial_scale():
    white = Terrain.parse("rough:0.04")
    legacy = np.random.default_rng(0).uniform(0.0, 0.04, size=white.grid().shape)
    legacy[(np.abs(np.linspace(-5, 5, legacy.shape[0]))[None, :] <= 0.5)
           & (np.abs(np.linspace(-5, 5, legacy.shape[0]))[:, None] <= 0.5)] = 0.0
    assert np.array_equal(white.grid(), legacy)           # the old per-cell noise, bit for bit
    smooth = Terrain.parse("rough:0.04,0.1,3").grid()
    assert 0.0 <= smooth.min() and smooth.max() <= 0.04
    away = smooth[:, 300:]                                 # x > 1 m, past the flat start
    assert np.abs(np.diff(away, axis=1)).max() <= 0.04 * 0.02 / 0.1 + 1e-12   # slope bounded by A / scale
    assert not np.array_equal(smooth, Terrain.parse("rough:0.04,0.1,4").grid())


def test_walk_takes_a_board_and_refuses_a_bad_terrain_in_one_line(capsys):
    assert main(["walk", "--robot", "littledog", "--gait", "crawl", "--terrain", "board:3", "--seconds", "0.5"]) == 0
    capsys.readouterr()
    assert main(["walk", "--robot", "littledog", "--terrain", "board:two", "--seconds", "0.5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "board" in err[0]
