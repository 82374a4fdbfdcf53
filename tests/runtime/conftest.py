"""Fixtures shared by the runtime tests: unitree_rl_gym's Go2 policy (tests/data) wrapped once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from unilegs.export import cli as export_cli

FOREIGN_GO2 = Path(__file__).resolve().parents[1] / "data" / "unitree_rl_gym_go2"


@pytest.fixture(scope="session")
def wrapped(tmp_path_factory):
    """``unilegs-export --wrap`` of motion.pt with the legged_gym Go2 layout: a self-describing UniLegs ONNX."""
    out = tmp_path_factory.mktemp("wrap") / "go2_legged_gym.onnx"
    assert (
        export_cli.main(
            ["--wrap", str(FOREIGN_GO2 / "motion.pt"), "--layout", "legged_gym_go2", "--robot", "go2", "-o", str(out)]
        )
        == 0
    )
    return out
