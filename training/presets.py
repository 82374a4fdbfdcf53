"""Training configuration: ``configs/training/base.toml`` + a preset file + overrides, as one plain dict.

Why plain dicts: rsl-rl-lib 5.5.1 takes its runner/algorithm/model configuration as a dict that names classes
(``class_name``), and a dict round-trips to TOML, so the exact configuration of a run is saved beside its
checkpoints and can be loaded again for ``--resume`` or evaluation.
"""

from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

CONFIG_PACKAGE = "unilegs.configs"
PRESETS = ("cpu", "paper")


def _read_toml(name_or_path: str | Path) -> dict:
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        return tomllib.loads(path.read_text())
    res = resources.files(CONFIG_PACKAGE).joinpath("training", f"{name_or_path}.toml")
    if not res.is_file():
        raise ValueError(f"unknown training preset {name_or_path!r}; presets: {', '.join(PRESETS)} "
                         "(or pass the path of a .toml file)")
    return tomllib.loads(res.read_text())


def deep_merge(base: dict, over: dict) -> dict:
    """``base`` updated recursively with ``over`` (tables merge, everything else is replaced); inputs untouched."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def set_path(cfg: dict, dotted: str, value: Any) -> None:
    """``set_path(cfg, "env.num_envs", 64)``: set a nested key, creating tables on the way."""
    *tables, key = dotted.split(".")
    node = cfg
    for t in tables:
        node = node.setdefault(t, {})
    node[key] = value


def load_config(preset: str | Path = "cpu", overrides: dict | None = None) -> dict:
    """The resolved configuration of a preset: base.toml, then the preset file, then ``overrides`` (nested dict)."""
    cfg = deep_merge(_read_toml("base"), _read_toml(preset))
    cfg["preset"] = str(preset)
    if overrides:
        cfg = deep_merge(cfg, overrides)
    return cfg


def runner_config(cfg: dict) -> dict:
    """The dict ``rsl_rl.runners.OnPolicyRunner`` takes, cut out of a resolved configuration."""
    r = cfg["runner"]
    return {
        "num_steps_per_env": int(r["num_steps_per_env"]),
        "save_interval": int(r["save_interval"]),
        "check_for_nan": bool(r.get("check_for_nan", True)),
        "logger": r.get("logger", "tensorboard"),
        "obs_groups": copy.deepcopy(r["obs_groups"]),
        "run_name": cfg.get("run_name", ""),
        "algorithm": copy.deepcopy(cfg["algorithm"]),
        "actor": copy.deepcopy(cfg["actor"]),
        "critic": copy.deepcopy(cfg["critic"]),
    }


# ---- TOML writing (tomllib only reads) ------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v) if not isinstance(v, float) or v == v else "nan"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        return '""'
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(cfg: dict) -> str:
    """Serialise a config dict (tables, scalars, lists) to TOML text that ``tomllib`` reads back identically."""
    lines: list[str] = []

    def table(node: dict, prefix: str) -> None:
        scalars = {k: v for k, v in node.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in node.items() if isinstance(v, dict)}
        if prefix and (scalars or not tables):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in tables.items():
            table(v, f"{prefix}.{k}" if prefix else k)

    table(cfg, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def save_config(cfg: dict, path: str | Path) -> None:
    Path(path).write_text(to_toml(cfg))


def read_config(path: str | Path) -> dict:
    return tomllib.loads(Path(path).read_text())
