"""Every reward term against a value computed by hand for one known state; the total's dt scaling and clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from unilegs.training import rewards as R
from unilegs.training.presets import load_config


def state(**over) -> R.RewardState:
    """One env, 2 joints, 2 feet, numbers chosen so each term is easy to compute by hand."""
    s = dict(
        dt=0.02,
        command=np.array([[1.0, 0.5, 0.3]]),
        lin_vel=np.array([[0.8, 0.2, 0.1]]),
        ang_vel=np.array([[0.2, -0.1, 0.5]]),
        gravity=np.array([[0.1, -0.2, -0.97]]),
        q=np.array([[0.1, -1.0]]),
        dq=np.array([[2.0, -1.0]]),
        dq_prev=np.array([[1.0, 1.0]]),
        tau=np.array([[3.0, 4.0]]),
        default_pose=np.array([0.0, -1.2]),
        base_height=np.array([0.25]),
        height_target=0.30,
        foot_height=np.array([[0.02, 0.10]]),
        foot_vel_xy=np.array([[0.5, 1.0]]),
        contact=np.array([[False, True]]),
        first_contact=np.array([[False, True]]),
        air_time=np.array([[0.1, 0.4]]),
        action=np.array([[0.5, -0.5]]),
        action_prev=np.array([[0.2, 0.0]]),
        action_prev2=np.array([[0.0, 0.1]]),
        tracking_coef=4.0,
        clearance_height=0.08,
        air_time_threshold=0.25,
        max_swing_time=0.5,
        power_distribution_exponent=2.0,
    )
    s.update(over)
    return R.RewardState(**s)


HAND = {
    "lin_vel_tracking": math.exp(-4 * (0.2**2 + 0.3**2)),
    "ang_vel_tracking": math.exp(-4 * 0.2**2),
    "lin_vel_z": 0.01,
    "ang_vel_xy": 0.04 + 0.01,
    "orientation": 0.01 + 0.04,
    "joint_acc": (1.0 / 0.02) ** 2 + (2.0 / 0.02) ** 2,  # dq - dq_prev = (1, -2)
    "joint_power": 3 * 2 + 4 * 1,
    "body_height": 0.05**2,
    "foot_clearance": (0.06**2) * 0.5 + (0.02**2) * 1.0,
    "action_rate": 0.3**2 + 0.5**2,
    "smoothness": (0.5 - 0.4 + 0.0) ** 2 + (-0.5 - 0.0 + 0.1) ** 2,
    "power_distribution": np.var([6.0, -4.0]) ** 2,  # tau * dq = (6, -4), var 25, squared 625
    "feet_air_time": 0.4 - 0.25,  # foot 2 touched down after 0.4 s
    "swing_height": (0.02 / 0.08) / 2 * math.exp(-4 * (0.2**2 + 0.3**2)),  # foot 1 up 2 of 8 cm; x tracking
    "stand_still": 0.0,  # a motion is commanded
}


@pytest.mark.parametrize("name", list(HAND))
def test_term_by_hand(name):
    assert R.TERMS[name](state())[0] == pytest.approx(HAND[name], rel=1e-9, abs=1e-12)


def test_every_term_is_checked_and_paper_terms_exist():
    assert set(HAND) == set(R.TERMS)
    assert set(R.PAPER_TERMS) <= set(R.TERMS)


def test_gated_extras():
    still = dict(command=np.zeros((1, 3)))
    assert R.feet_air_time(state(**still))[0] == 0.0
    assert R.swing_height(state(**still))[0] == 0.0
    assert R.stand_still(state(**still))[0] == pytest.approx(0.1 + 0.2)
    # a foot held up longer than max_swing_time earns nothing
    assert R.swing_height(state(air_time=np.array([[0.6, 0.0]])))[0] == 0.0
    # the milder reading of Table II's power_distribution
    assert R.power_distribution(state(power_distribution_exponent=1.0))[0] == pytest.approx(25.0)
    # perfect tracking scores the maximum 1
    assert R.lin_vel_tracking(state(lin_vel=np.array([[1.0, 0.5, 0.0]])))[0] == 1.0


def test_swing_gate_lin_ang_also_needs_the_turn():
    lin = R.swing_height(state())[0]
    both = R.swing_height(state(swing_gate="lin_ang"))[0]
    assert both == pytest.approx(lin * math.exp(-4 * 0.2**2), rel=1e-12)  # wz 0.5 for 0.3
    turning = state(swing_gate="lin_ang", ang_vel=np.array([[0.2, -0.1, 0.3]]))
    assert R.swing_height(turning)[0] == pytest.approx(lin, rel=1e-12)  # turning as commanded: the same as "lin"


def test_swing_gate_from_config():
    rewards = load_config("cpu")["rewards"]
    assert R.reward_params(rewards, 0.4)["swing_gate"] == "lin"
    old = {k: v for k, v in rewards.items() if k != "swing_gate"}  # a run's config.toml from before the key
    assert R.reward_params(old, 0.4)["swing_gate"] == "lin"
    with pytest.raises(ValueError, match="swing_gate must be one of lin, lin_ang"):
        R.reward_params({**rewards, "swing_gate": "ang"}, 0.4)


def test_paper_weights_in_the_config():
    scales = load_config("cpu")["rewards"]["scales"]
    paper = {
        "lin_vel_tracking": 1.0,
        "ang_vel_tracking": 0.5,
        "lin_vel_z": -2.0,
        "ang_vel_xy": -0.05,
        "orientation": -0.2,
        "joint_acc": -2.5e-7,
        "joint_power": -2e-5,
        "body_height": -1.0,
        "foot_clearance": -0.01,
        "action_rate": -0.01,
        "smoothness": -0.01,
        "power_distribution": -1e-5,
    }
    for k, w in paper.items():
        assert scales[k] == w, k


def test_total_is_weighted_times_dt_and_clipped():
    cfg = {"scales": {"lin_vel_tracking": 1.0, "lin_vel_z": -2.0}, "only_positive": False}
    s = state()
    total, terms = R.RewardFunction(cfg)(s)
    assert total[0] == pytest.approx((HAND["lin_vel_tracking"] - 2.0 * 0.01) * 0.02)
    np.testing.assert_allclose(terms[:, 0], [HAND["lin_vel_tracking"] * 0.02, -0.02 * 0.02])
    big = {"scales": {"lin_vel_z": -2.0}, "only_positive": True}
    assert R.RewardFunction(big)(s)[0][0] == 0.0
    assert R.RewardFunction({**big, "only_positive": False})(s)[0][0] < 0.0
    with pytest.raises(ValueError, match="unknown reward terms"):
        R.RewardFunction({"scales": {"walk_nicely": 1.0}})
