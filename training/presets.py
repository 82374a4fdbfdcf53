"""Training configuration: ``configs/training/base.toml`` + a preset file + overrides, as one plain dict.

Why plain dicts: rsl-rl-lib 5.5.1 takes its runner/algorithm/model configuration as a dict that names classes
(``class_name``), and a dict round-trips to TOML, so the exact configuration of a run is saved beside its
checkpoints and can be loaded again for ``--resume`` or evaluation.

The schema is ``base.toml`` itself: it holds every key with its default (defaults are written nowhere else) and its
type. ``validate`` refuses a key that base.toml does not have, with the nearest valid name, and a value of another
type. Tables whose keys name things elsewhere are checked against those: ``rewards.scales`` against the reward
terms, ``terrain.proportions`` against the tile types, ``algorithm`` / ``actor`` / ``critic`` /
``*.distribution_cfg`` against the keyword arguments of the rsl_rl classes they name.
"""

from __future__ import annotations

import copy
import difflib
import importlib
import inspect
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w

CONFIG_PACKAGE = "unilegs.configs"
TRAINING_PRESETS = ("cpu", "paper")


def _read_toml(name_or_path: str | Path) -> dict:
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.is_file():
        try:
            return tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise ValueError(f"{path}: not valid TOML ({e})") from None
    res = resources.files(CONFIG_PACKAGE).joinpath("training", f"{name_or_path}.toml")
    if not res.is_file():
        raise ValueError(
            f"unknown training preset {name_or_path!r}; presets: {', '.join(TRAINING_PRESETS)} "
            "(or pass the path of a .toml file)"
        )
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


def load_config(preset: str | Path = "cpu", overrides: dict | None = None) -> dict:
    """The resolved configuration of a preset: base.toml, then the preset file, then ``overrides`` (nested dict);
    validated against base.toml (``validate``)."""
    base = _read_toml("base")
    preset_cfg = _read_toml(preset)
    validate(preset_cfg, base, where=f"preset {preset}")
    cfg = deep_merge(base, preset_cfg)
    cfg["preset"] = str(preset)
    if overrides:
        validate(overrides, base, where="overrides")
        cfg = deep_merge(cfg, overrides)
    from unilegs.training.families import family_config  # here, not at the top: families imports ConfigError

    family_config(cfg["family"])  # bad [family] values fail here, in one line, before a run writes anything
    return cfg


class ConfigError(ValueError):
    """A training config key that does not exist, or a value of the wrong type; the message names the key."""


def parse_set(items: list[str]) -> dict:
    """``["algorithm.entropy_coef=0.001", 'terrain.kind="rough"']`` -> the nested overrides dict. Values are TOML
    (numbers, booleans, quoted strings, arrays); a bare word that is not TOML is taken as a string."""
    over: dict = {}
    for item in items:
        key, eq, text = item.partition("=")
        path = key.strip().split(".")
        if not eq or len(path) < 2 or not all(path):  # top-level keys (robot, seed, preset) are the run's own
            raise ConfigError(f"--set {item!r}: expected SECTION.KEY=VALUE, e.g. algorithm.entropy_coef=0.001")
        try:
            value = tomllib.loads(f"v = {text.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"--set {item!r}: not a finite number")
        node = over
        for part in path[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {item!r}: {part} was given a value above")
        node[path[-1]] = value
    return over


RUN_KEYS = {
    "preset": str,
    "robot": str,
    "seed": int,
    "run_name": str,
    "init": str,
}  # written by unilegs-train into config.toml


ANY_KEY = frozenset({"*"})  # a class that takes **kwargs: any key may be meant for it


def _open_keys(path: str, node: dict) -> frozenset[str] | set[str]:
    """The valid keys of a table beyond those base.toml lists (empty for an ordinary table)."""
    if path == "rewards.scales":
        from unilegs.training.rewards import TERMS

        return set(TERMS)
    if path == "commands":  # ranges default to the robot description's, so base.toml only names them in comments
        return {"vx", "vy", "wz"}
    if path == "terrain.proportions":
        from unilegs.training.terrain import TILE_TYPES

        return set(TILE_TYPES)
    if path in ("algorithm", "actor", "critic") or path.endswith("distribution_cfg"):
        return _class_kwargs(node.get("class_name"), path)
    return set()


def _class_kwargs(class_name: str | None, path: str) -> frozenset[str] | set[str]:
    """The keyword arguments of an rsl_rl class named as rsl_rl's ``resolve_class`` does (``ANY_KEY``: **kwargs)."""
    defaults = {"algorithm": "PPO", "actor": "MLPModel", "critic": "MLPModel"}
    name = class_name or defaults.get(path, "GaussianDistribution")
    if ":" in name:
        mod, _, attr = name.partition(":")
    else:
        kind = "algorithms" if path == "algorithm" else "modules" if "distribution" in path else "models"
        mod, attr = f"rsl_rl.{kind}", name
    try:
        cls = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as e:
        raise ConfigError(f"{path}.class_name = {name!r}: no such class ({e})") from e
    keys: set[str] = {"class_name"}
    for klass in inspect.getmro(cls):
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        params = inspect.signature(init).parameters.values()
        keys |= {p.name for p in params if p.kind is p.KEYWORD_ONLY or p.kind is p.POSITIONAL_OR_KEYWORD}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            return keys
    return ANY_KEY


def _same_type(value: Any, default: Any) -> bool:
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, int | float):
        return isinstance(value, int | float)
    if isinstance(default, list):
        return isinstance(value, list)
    return isinstance(value, type(default))


def validate(cfg: dict, schema: dict, where: str = "config", path: str = "") -> None:
    """Refuse keys that ``schema`` (base.toml) does not have and values whose type differs from the default's."""
    open_keys = _open_keys(path, cfg)
    for key, value in cfg.items():
        full = f"{path}.{key}" if path else key
        if not path and key in RUN_KEYS:
            if not isinstance(value, RUN_KEYS[key]):
                raise ConfigError(f"{where}: {full} must be a {RUN_KEYS[key].__name__}, got {value!r}")
            continue
        known = set(schema) | open_keys
        if key not in known and open_keys is not ANY_KEY:
            near = difflib.get_close_matches(key, sorted(known), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(sorted(known))}"
            raise ConfigError(f"{where}: unknown config key {full!r}{hint}")
        default = schema.get(key)
        if isinstance(default, dict) or isinstance(value, dict):
            if not (isinstance(value, dict) and isinstance(default, dict | type(None))):
                raise ConfigError(f"{where}: {full} must be a table, got {value!r}")
            validate(value, default or {}, where, full)
        elif default is not None and not _same_type(value, default):
            raise ConfigError(f"{where}: {full} = {value!r} has the wrong type (base.toml: {default!r})")


def env_config_of(run_cfg: dict) -> dict:
    """The env config to roll a trained policy out in: its run's own config when it fits today's schema and has
    every key of it, else (a run of an older schema: keys renamed or added since) the current config of its preset
    with the run's values laid over it where today's schema still has the key, the keys the run lacks at today's
    defaults (``ABSENT_MEANT``'s at what their absence meant then), and every switchable item the run did not know
    of (a table with an ``enabled`` key: a randomisation item, ``[family]``) off, as it was in that run; a note on
    stderr says which."""
    current = load_config(run_cfg.get("preset", "cpu") if run_cfg.get("preset") in TRAINING_PRESETS else "cpu")
    try:
        validate(run_cfg, current, where="run config")
    except ConfigError as e:
        why = str(e)
    else:
        lacks = _missing_keys(current, run_cfg)
        if not lacks:
            return run_cfg
        why = f"run config predates {', '.join(lacks)}"
    import sys

    print(
        f"note: {why}; rolling out in the current {current['preset']} preset's env with the run's own values "
        "(terrain, randomisation) laid over it and the items it did not have off",
        file=sys.stderr,
    )
    out = _overlay(current, run_cfg) | {k: v for k, v in run_cfg.items() if k in RUN_KEYS}
    for key in _missing_keys(current, run_cfg):  # where the code knows what the absence meant, keep that meaning
        if key in ABSENT_MEANT:
            section, name = key.split(".")
            out[section][name] = ABSENT_MEANT[key]
    return out


# What a key meant in the runs written before it existed, where that is not today's default (LocomotionEnv reads a
# missing critic_frames the same way: the critic saw all H frames)
ABSENT_MEANT: dict[str, Any] = {"env.critic_frames": 0}


def _missing_keys(current: dict, run: dict, path: str = "") -> list[str]:
    """The keys of ``current`` that ``run`` lacks (a missing table named once, not its keys); ``preset`` aside."""
    out: list[str] = []
    for key, default in current.items():
        full = f"{path}.{key}" if path else key
        if key not in run:
            if path or key not in RUN_KEYS:
                out.append(full)
        elif isinstance(default, dict) and isinstance(run[key], dict):
            out += _missing_keys(default, run[key], full)
    return out


def _overlay(current: dict, run: dict) -> dict:
    """``current`` with ``run``'s values where the key still exists with a value of the same kind; tables ``run``
    lacks that have an ``enabled`` switch come out disabled (the item did not exist when ``run`` trained)."""
    out: dict = {}
    for key, default in current.items():
        if isinstance(default, dict):
            if key in run and isinstance(run[key], dict):
                out[key] = _overlay(default, run[key])
            else:
                out[key] = _overlay(default, {"enabled": False} if "enabled" in default else {})
        elif key in run and _same_type(run[key], default):
            out[key] = run[key]
        else:
            out[key] = default
    return out


def runner_config(cfg: dict) -> dict:
    """The dict ``rsl_rl.runners.OnPolicyRunner`` takes, cut out of a resolved configuration."""
    r = cfg["runner"]
    return {
        "num_steps_per_env": int(r["num_steps_per_env"]),
        "save_interval": int(r["save_interval"]),
        "check_for_nan": bool(r["check_for_nan"]),
        "logger": r["logger"],
        "obs_groups": copy.deepcopy(r["obs_groups"]),
        "run_name": cfg.get("run_name", ""),
        "algorithm": copy.deepcopy(cfg["algorithm"]),
        "actor": copy.deepcopy(cfg["actor"]),
        "critic": copy.deepcopy(cfg["critic"]),
    }


def to_toml(cfg: dict) -> str:
    """A config dict as TOML text (tomli-w); ``tomllib`` reads it back identically. TOML has no null: a ``None``
    is refused with the key that holds it (a config never needs one: leave the key out instead)."""

    def check(node: Any, path: str) -> None:
        if node is None:
            raise TypeError(f"config key {path} is None; TOML has no null")
        if isinstance(node, dict):
            for k, v in node.items():
                check(v, f"{path}.{k}" if path else k)
        elif isinstance(node, list | tuple):
            for i, v in enumerate(node):
                check(v, f"{path}[{i}]")

    check(cfg, "")
    return tomli_w.dumps(cfg)


def save_config(cfg: dict, path: str | Path) -> None:
    Path(path).write_text(to_toml(cfg))


def read_config(path: str | Path) -> dict:
    return tomllib.loads(Path(path).read_text())
