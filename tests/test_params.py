import math

import numpy as np
import pytest

from mt_gym.plant import MusculotendonParams, PlantParams


def test_defaults_match_the_paper_and_plant_notes():
    m = MusculotendonParams()
    assert (m.optimal_fiber_length, m.tendon_slack_length, m.max_isometric_force) == (
        0.2703, 0.0604, 101.58)
    assert (m.time_scale, m.activation_time, m.deactivation_time) == (0.1, 0.015, 0.050)
    vm = 0.2703 / 0.1
    assert m.stiffness == pytest.approx(30 * 101.58 / 0.0604)
    assert m.force_decay_rate == pytest.approx(30 * vm / 0.0604)
    assert m.force_rate_per_activation == pytest.approx(30 * 101.58 * vm / 0.0604)
    # by hand from eq. (6) and the printed numbers: k ≈ 50 454 N/m, b ≈ 1342.5 1/s,
    # g ≈ 136 376 N/s, c = 20, 46.67, 66.67 1/s
    assert round(m.stiffness) == 50454 and round(m.force_rate_per_activation) == 136376
    assert m.force_decay_rate == pytest.approx(1342.5, abs=0.1)
    assert (m.c1, m.c2, m.c3) == pytest.approx((20.0, 46.6667, 66.6667), abs=1e-4)
    p = PlantParams()
    assert (p.mass, p.viscosity) == (3.8, 1.0)
    assert p.muscle1 == p.muscle2


def test_default_geometry_puts_fibres_at_optimal_length_at_the_target():
    p = PlantParams()
    m = p.muscle1
    assert p.target - m.tendon_slack_length == pytest.approx(m.optimal_fiber_length)
    assert p.length - p.target - m.tendon_slack_length == pytest.approx(m.optimal_fiber_length)
    assert p.error_range == pytest.approx((-0.5 * 0.2703, 0.5 * 0.2703))
    assert p.error_bound == pytest.approx(0.13515)


@pytest.mark.parametrize(("params", "field"), [
    *((MusculotendonParams, f) for f in ("optimal_fiber_length", "tendon_slack_length",
                                          "max_isometric_force", "time_scale",
                                          "activation_time", "deactivation_time")),
    *((PlantParams, f) for f in ("mass", "viscosity", "length", "target"))])
@pytest.mark.parametrize("bad", [0.0, -2.0, math.nan, math.inf])
def test_params_reject_non_positive_or_non_finite(params, field, bad):
    with pytest.raises(ValueError, match=field):
        params(**{field: bad})


def test_muscle_rejects_beta_outside_unit_interval():
    with pytest.raises(ValueError, match="deactivation_time"):
        MusculotendonParams(activation_time=0.05, deactivation_time=0.05)
    with pytest.raises(ValueError, match="beta"):
        MusculotendonParams(activation_time=0.06, deactivation_time=0.05)


def test_plant_rejects_infeasible_geometry():
    with pytest.raises(ValueError, match="target"):
        PlantParams(target=0.1)  # fibre 1 far shorter than 0.5 L0M
    with pytest.raises(ValueError, match="length"):
        PlantParams(length=2.0)  # no position keeps both fibres in range
    with pytest.raises(ValueError, match="muscle1"):
        PlantParams(muscle1="brachioradialis")


def test_asymmetric_geometry_gives_asymmetric_error_range():
    p = PlantParams(target=0.36, length=0.6614)
    lo, hi = p.error_range
    assert lo == pytest.approx(0.36 - (0.0604 + 1.5 * 0.2703))
    assert hi == pytest.approx(0.36 - (0.0604 + 0.5 * 0.2703))
    assert p.error_bound == pytest.approx(min(-lo, hi))
    assert p.error_scale == pytest.approx(max(-lo, hi)) and p.error_scale > p.error_bound


def test_params_are_frozen_and_hashable():
    p = PlantParams()
    with pytest.raises(AttributeError):
        p.mass = 1.0  # type: ignore[misc]
    assert hash(p) == hash(PlantParams()) and p == PlantParams()
    assert np.isfinite(p.length)
