"""Scenario parameters drawn per seed (``vary``): deterministic, in range, independent of
the run's own noise stream, and checked when the scenario is loaded."""

import numpy as np
import pytest

from mmtrack.errors import ConfigError
from mmtrack.jobs.simulate import scenario_path
from mmtrack.sim.scenario import load_scenarios


@pytest.fixture(scope="module")
def realistic():
    return load_scenarios([scenario_path("realistic")])


def test_draws_are_per_seed_and_in_range(realistic):
    a, b = realistic.sampled(3), realistic.sampled(3)
    assert a == b and not a.vary  # the same seed, the same draws; nothing left to draw
    draws = [realistic.sampled(seed) for seed in range(200)]
    masses = np.array([d.payload.mass for d in draws])
    assert masses.min() >= 0.0 and masses.max() <= 3.0 and len(set(masses)) == 200
    offsets = np.array([d.part.offset[:2] for d in draws])
    assert np.abs(offsets).max() <= 0.014 and np.hypot(*offsets.T).max() <= 0.02
    assert {d.delay_periods for d in draws} == {1, 2}
    present = sum(len(d.obstacles) for d in draws)
    assert 70 <= present <= 130  # the post on about half the seeds
    assert all(0.95 <= d.link_mass_scale <= 1.05 for d in draws)


def test_unvaried_scenario_is_unchanged(realistic):
    plain = load_scenarios([scenario_path("noise_delay")])
    assert plain.sampled(5) is plain


def test_bad_vary_keys_fail_at_load(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nvary:\n  payload.mass: {uniform: [0, 1]}\n")
    with pytest.raises(ConfigError, match="no payload"):
        load_scenarios([bad])
    bad.write_text("name: bad\nvary:\n  slip.grip: {uniform: [0, 1]}\n")
    with pytest.raises(ConfigError, match=r"no slip\.grip"):
        load_scenarios([bad])
    bad.write_text("name: bad\nvary:\n  slip.longitudinal: {uniform: [0, 1], normal: [0, 1]}\n")
    with pytest.raises(ConfigError, match="exactly one"):
        load_scenarios([bad])
    bad.write_text("name: bad\nvary:\n  slip.longitudinal: {uniform: [1.2, 1.5]}\n")
    with pytest.raises(ConfigError, match="longitudinal"):
        load_scenarios([bad])  # a draw the parameter refuses: caught on the check draw


def test_plant_and_controller_are_the_draws(robot, shipped_reference, monkeypatch):
    """Whoever tracks (the CLI's job, a sweep worker), the plant carries the drawn slip and
    link masses and the controller compensates the drawn delay: the drawn scenario, not the
    file's base values (a sweep worker once built both from the undrawn file)."""
    from mmtrack.jobs import simulate as job
    from mmtrack.sim.scenario import Scenario

    built = {}
    real_plant, real_controller = job.scenario_plant, job.make_controller

    def plant(robot, scenario, config):
        built["plant"] = scenario
        return real_plant(robot, scenario, config)

    def controller(robot, cfg, scenario=None):
        built["controller"] = scenario
        return real_controller(robot, cfg, scenario)

    monkeypatch.setattr(job, "scenario_plant", plant)
    monkeypatch.setattr(job, "make_controller", controller)
    reference = shipped_reference("straight_pass.yaml")
    scenario = load_scenarios([scenario_path("realistic")])
    cfg = job.load_simulate_config(None, None, ["mpc.horizon=5"])
    seed = next(s for s in range(50) if scenario.sampled(s).delay_periods == 2)
    monkeypatch.setattr(job, "simulate", lambda *args, **kwargs: None)  # the build is enough
    job.track(robot, reference, cfg, scenario, seed)
    drawn = scenario.sampled(seed).placed(reference)
    for used in (built["plant"], built["controller"]):
        assert isinstance(used, Scenario) and not used.vary
        assert used.slip == drawn.slip and used.delay_periods == 2
        assert used.link_mass_scale == drawn.link_mass_scale != 1.0
