"""Shared test setup: Menagerie models come from the read-only shared folder (no downloads in tests)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

_SHARED = Path(__file__).resolve().parents[2] / "shared" / "menagerie"
if "MENAGERIE_ROOT" not in os.environ and _SHARED.is_dir():
    os.environ["MENAGERIE_ROOT"] = str(_SHARED)


@pytest.fixture
def go2():
    from unilegs.robot import load_robot

    return load_robot("go2")


def menagerie_available() -> bool:
    return bool(os.environ.get("MENAGERIE_ROOT")) and Path(os.environ["MENAGERIE_ROOT"], "unitree_go2").is_dir()
