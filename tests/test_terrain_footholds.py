"""Terrain-aware footholds and swings: the quality map forbids edges and gaps, footholds leave them
for good ground near the nominal one, swings clear the map and keep-out spheres smoothly."""
import numpy as np
import pytest

from stridelab.control import make_reference_controller
from stridelab.envs import Simulator, Terrain
from stridelab.models import load_robot
from stridelab.mpc import SwingTrajectory
from stridelab.mpc.terrain_footholds import TerrainPlanner, TerrainPlanningConfig, quality_cost

H = 0.146      # LittleDog's standing height, the unit of the planner's shares


def step_heights(x, y):
    return np.where(np.asarray(x) > 0.2, 0.05, 0.0) + 0.0 * np.asarray(y)


def gap_heights(x, y):
    x = np.asarray(x)
    return np.where((x > 0.18) & (x < 0.22), -0.07, 0.0) + 0.0 * np.asarray(y)


def _planner(fn):
    p = TerrainPlanner(fn, H, 4, foot_radius=0.0103)
    p.update(0.0, (0.0, 0.0))
    return p


def test_quality_cost_forbids_edges_and_gaps_and_keeps_flat_ground_free():
    for fn, x_bad in ((step_heights, 0.2), (gap_heights, 0.2)):
        p = _planner(fn)
        r, c = p.map.cell(np.array([x_bad, 0.0]))
        assert np.isinf(p.cost[r, c])
        r, c = p.map.cell(np.array([-0.2, 0.0]))
        assert p.cost[r, c] == pytest.approx(0.0, abs=1e-9)
    z = np.zeros((30, 30))
    assert np.all(quality_cost(z, 0.01, H, 0.01, TerrainPlanningConfig()) == 0.0)


@pytest.mark.parametrize("fn", [step_heights, gap_heights])
def test_a_foothold_on_an_edge_or_in_a_gap_moves_to_good_ground_within_the_search_radius(fn):
    p = _planner(fn)
    nominal = np.array([0.205, 0.03, fn(0.205, 0.03)])
    chosen = p.select(0, nominal)
    r, c = p.map.cell(chosen[:2])
    assert np.isfinite(p.cost[r, c]) and p.cost[r, c] < 0.5
    assert np.hypot(*(chosen[:2] - nominal[:2])) <= 1.5 * p.cfg.search_back_share * H + 1e-9
    assert chosen[2] == pytest.approx(float(fn(chosen[0], chosen[1])), abs=1e-9)
    # a good nominal foothold stays where it is
    good = np.array([-0.1, 0.0, 0.0])
    assert np.allclose(p.select(1, good)[:2], good[:2], atol=0.006)
    # and a swing keeps its offset from the nominal foothold while that one drifts a little
    assert np.allclose(p.select(0, nominal + [0.005, 0.0, 0.0])[:2], chosen[:2] + [0.005, 0.0])


def _path(traj, n=401):
    u = np.linspace(0, 1, n)
    samples = [traj.sample(x) for x in u]
    return u, np.array([s[0] for s in samples]), np.array([s[1] for s in samples]), np.array([s[2] for s in samples])


def _assert_smooth(traj):
    u, p, v, a = _path(traj)
    du = (u[1] - u[0]) * traj.duration
    # velocity is the derivative of position and acceleration of velocity (no jumps)
    assert np.allclose(np.gradient(p, du, axis=0)[2:-2], v[2:-2], atol=2e-2 * np.abs(v).max() + 1e-6)
    assert np.allclose(np.gradient(v, du, axis=0)[2:-2], a[2:-2], atol=3e-2 * np.abs(a).max() + 1e-6)
    assert np.abs(np.diff(v, axis=0)).max() < 0.05 * np.abs(v).max() + 1e-9
    return p


def test_a_swing_over_a_step_clears_the_map_with_continuous_velocity_and_acceleration():
    p = _planner(step_heights)
    traj = SwingTrajectory(np.array([0.15, 0.0, 0.0103]), np.array([0.26, 0.0, 0.0603]), 0.03, 0.15)
    p.clear_swing(traj, 0.0103)
    pos = _assert_smooth(traj)
    for x, z in zip(pos[:, 0], pos[:, 2]):
        if 0.2 - 0.012 <= x <= 0.26 - 0.025:
            assert z >= 0.05 + 0.0103 + 0.5 * p.cfg.clearance_share * H


def test_a_keep_out_sphere_is_cleared_smoothly():
    center = np.array([0.05, 0.0, 0.02])
    traj = SwingTrajectory(np.zeros(3), np.array([0.1, 0.0, 0.0]), 0.01, 0.2, keep_out_center=center,
                           keep_out_radius=0.03)
    pos = _assert_smooth(traj)
    assert np.min(np.linalg.norm(pos - center, axis=1)) >= 0.03 - 1e-3


def test_the_stage_exists_only_on_a_heightfield_and_for_any_quadruped():
    dog = load_robot("littledog")
    assert make_reference_controller(dog, "trot").terrain_stage is None
    assert make_reference_controller(dog, "trot", terrain=Terrain.parse("flat")).terrain_stage is None
    jidog = load_robot("jidog8")
    sim = Simulator(jidog, terrain="board:1")
    ctrl = make_reference_controller(jidog, "trot", terrain=sim.terrain)
    assert ctrl.terrain_stage is not None
    from stridelab.models import Command
    ctrl.reset(sim.state())
    for _ in range(100):
        sim.step(ctrl.act(sim.state(), Command(vx=0.2, gait="trot")), round(ctrl.control_dt / sim.dt))
    assert sim.fell() is None and ctrl.terrain_stage.planner.map is not None


def test_the_heightmap_takes_noise_and_a_delay():
    cfg = TerrainPlanningConfig(noise_std=0.002, delay_s=0.1, update_every_s=0.05)
    p = TerrainPlanner(step_heights, H, 4, 0.0103, cfg)
    p.update(0.0, (0.0, 0.0))
    first = p.map
    assert 0.0005 < np.std(first.z[:, :5]) < 0.005          # flat ground, seen with noise
    for t in (0.05, 0.08):
        p.update(t, (0.3, 0.0))
    assert p.map is first                                     # the newer maps are not 0.1 s old yet
    p.update(0.16, (0.3, 0.0))
    assert p.map is not first and p.map.origin[0] > first.origin[0]
