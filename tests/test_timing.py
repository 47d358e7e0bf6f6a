"""Time laws: TOPP-RA's piecewise-constant-acceleration law and its jerk-limited smoothing,
checked against finite differences and their stated bounds on random speed profiles."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mmtrack.plan.timing import SmoothedTiming, Timing


def random_law(seed: int, n: int = 40) -> Timing:
    """A law at rest at both ends with random gridpoint spacings and speeds."""
    rng = np.random.default_rng(seed)
    s = np.concatenate(([0.0], np.cumsum(rng.uniform(0.01, 0.2, n - 1))))
    sd = rng.uniform(0.05, 1.5, n)
    sd[0] = sd[-1] = 0.0
    return Timing(s, sd)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), window=st.floats(0.02, 1.0))
def test_smoothed_law_is_a_rest_to_rest_motion_with_bounded_jerk(seed, window):
    law = random_law(seed)
    smooth = SmoothedTiming(law, window)
    assert smooth.duration == law.duration + window
    h = 1e-5
    t = np.linspace(0.0, smooth.duration, 2001)
    s, sd, sdd = smooth.at(t)
    # rest to rest, along the same path
    np.testing.assert_allclose(
        smooth.at(np.array([0.0, smooth.duration])), [[0, law.s[-1]], [0, 0], [0, 0]], atol=1e-9
    )
    assert np.all(np.diff(s) >= -1e-12) and s.min() >= -1e-12 and s.max() <= law.s[-1] + 1e-9
    # the derivatives are the derivatives
    up, down = smooth.at(t + h), smooth.at(t - h)
    inside = (t > h) & (t < smooth.duration - h)
    np.testing.assert_allclose(((up[0] - down[0]) / (2 * h))[inside], sd[inside], atol=1e-6)
    kinks = h * (law.sdd.max() - law.sdd.min()) / window  # s̈ is piecewise linear
    np.testing.assert_allclose(((up[1] - down[1]) / (2 * h))[inside], sdd[inside], atol=kinks)
    # an average never exceeds what it averages; the jerk is bounded by the window
    _, law_sd, law_sdd = law.at(np.linspace(0.0, law.duration, 20001))
    assert sd.max() <= law_sd.max() + 1e-9
    assert np.abs(sdd).max() <= np.abs(law_sdd).max() + 1e-9
    jerk = np.abs(np.diff(sdd)) / np.diff(t)
    assert jerk.max() <= (law.sdd.max() - min(law.sdd.min(), 0.0)) / window * (1 + 1e-6)
    # time_at inverts the law where it moves
    moving = sd > 1e-3
    np.testing.assert_allclose(smooth.time_at(s[moving]), t[moving], atol=2e-3)


def test_the_integral_of_the_law_is_its_position_integrated():
    law = random_law(7)
    t = np.linspace(-0.5, law.duration + 0.5, 200_001)
    s = law.at(t)[0]
    numeric = np.concatenate(([0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * np.diff(t))))
    numeric -= np.interp(0.0, t, numeric)  # ∫ from 0
    np.testing.assert_allclose(law.integral_at(t)[t >= 0], numeric[t >= 0], atol=1e-6)
    assert np.all(law.integral_at(t[t < 0]) == 0.0)
    # outside the motion: at rest at the ends
    before, after = law.at(np.array([-1.0])), law.at(np.array([law.duration + 1.0]))
    np.testing.assert_allclose([v[0] for v in before], [0.0, 0.0, 0.0])
    np.testing.assert_allclose([v[0] for v in after], [law.s[-1], 0.0, 0.0], atol=1e-9)
