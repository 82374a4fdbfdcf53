"""Procedural terrain: one MuJoCo height field holding a grid of tiles, and a legged_gym-style level curriculum.

Why one height field: every simulation of a ``mujoco.batch.Batch`` shares one model, hence one ground. Each
simulation holds only its own robot, so all envs can stand on the same tile without touching; an env is "placed on a
tile" by setting its trunk's x/y.

Layout: rows along +x are difficulty levels 0 .. num_levels-1 (difficulty d = level / (num_levels - 1)), columns along
+y are terrain types (by proportion). Every tile has a flat ``platform`` at its centre (where robots spawn) and is at
height 0 on its border, so neighbouring tiles join without a step. Tile types:

* ``flat``; ``slope_up`` / ``slope_down``: a pyramid rising / falling towards the platform at 5..25 deg;
* ``stairs_up`` / ``stairs_down``: pyramid stairs, step height 0.1..0.3 x leg length;
* ``rough``: uniform noise on a 0.1 m lattice;
* ``gaps``: a ring-shaped ditch of width 0.1..0.8 x leg around the platform (its opening at the ground, to a cell).

Curriculum (legged_gym's rule, with progress along the commands for distance walked; ``Curriculum.update``): at an
env's reset it moves one level up after an episode that walked its commands without a fall, down after a fall or one
that walked too little of them; past the top level it restarts on a random level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from unilegs.mjcf import HeightField

TILE_TYPES = ("flat", "slope_up", "slope_down", "stairs_up", "stairs_down", "rough", "gaps")


def _lerp(rng_pair: list[float] | tuple[float, float], d: float) -> float:
    return float(rng_pair[0] + d * (rng_pair[1] - rng_pair[0]))


def make_tile(kind: str, d: float, n: int, cfg: dict, leg_length: float, rng: np.random.Generator) -> np.ndarray:
    """Heights (n, n) of one tile of ``kind`` at difficulty ``d`` in [0, 1]; row = y, column = x."""
    size = float(cfg["tile_size"])
    half, plat = size / 2.0, float(cfg["platform"]) / 2.0
    c = (np.arange(n) + 0.5) / n * size - half  # cell centres
    x, y = np.meshgrid(c, c)
    r = np.maximum(np.abs(x), np.abs(y))  # Chebyshev distance: square pyramids
    ramp = half - np.maximum(r, plat)  # 0 at the border, largest on the platform
    if kind == "flat":
        return np.zeros((n, n))
    if kind in ("slope_up", "slope_down"):
        h = np.tan(np.radians(_lerp(cfg["slope_deg"], d))) * ramp
        return h if kind == "slope_up" else -h
    if kind in ("stairs_up", "stairs_down"):
        step = _lerp(cfg["step_height"], d) * leg_length
        h = step * np.floor(ramp / float(cfg["step_width"]))
        return h if kind == "stairs_up" else -h
    if kind == "rough":
        amp = _lerp(cfg["rough_amplitude"], d)
        m = max(2, int(round(size / 0.1)))
        coarse = rng.uniform(-amp, amp, size=(m, m))
        idx = np.minimum((np.arange(n) * m) // n, m - 1)
        h = coarse[np.ix_(idx, idx)]
        h[r < plat] = 0.0
        return h
    if kind == "gaps":
        # The surface between two height-field vertices is linear, so k sunken vertices open a ditch (k + 1) cells
        # wide at the ground, where a foot falls in: k is chosen for that opening to be the width. (Sinking every
        # vertex within the width opened one cell more: a 4 cm crack was a 10 cm notch that trapped feet.)
        cell = size / n
        k = max(0, round(_lerp(cfg["gap_width"], d) * leg_length / cell) - 1)
        h = np.zeros((n, n))
        h[(r >= plat) & (r < plat + k * cell)] = -float(cfg["gap_depth"])
        return h
    raise ValueError(f"unknown terrain tile type {kind!r}; types: {', '.join(TILE_TYPES)}")


TERRAIN_KINDS = ("flat", "mixed") + TILE_TYPES[1:]

# Fixed evaluation difficulties (``unilegs-eval --difficulty``): one value per tile parameter, every tile alike.
DIFFICULTY = {
    "easy": {"slope_deg": 8.0, "step_height_leg": 0.10, "rough_amplitude": 0.02, "gap_width_m": 0.15},
    "medium": {"slope_deg": 15.0, "step_height_leg": 0.15, "rough_amplitude": 0.04, "gap_width_m": 0.30},
    "hard": {"slope_deg": 25.0, "step_height_leg": 0.25, "rough_amplitude": 0.06, "gap_width_m": 0.45},
}


def fixed_difficulty(cfg: dict, name: str, leg_length: float) -> dict:
    """A copy of the [terrain] table whose every level is the difficulty ``name`` (ranges collapsed to one value)."""
    if name not in DIFFICULTY:
        raise ValueError(f"unknown difficulty {name!r}; choose one of {', '.join(DIFFICULTY)}")
    d, out = DIFFICULTY[name], dict(cfg)
    out["slope_deg"] = [d["slope_deg"]] * 2
    out["step_height"] = [d["step_height_leg"]] * 2
    out["rough_amplitude"] = [d["rough_amplitude"]] * 2
    out["gap_width"] = [d["gap_width_m"] / leg_length] * 2  # the config's gaps are in leg lengths
    return out


def column_types(cfg: dict) -> list[str]:
    """The terrain type of each grid column."""
    ncol = int(cfg["num_cols"])
    if cfg["kind"] in TILE_TYPES:  # one tile type everywhere (evaluation per terrain, or a specialist)
        return [cfg["kind"]] * ncol
    if cfg["kind"] != "mixed":
        raise ValueError(
            f"terrain.kind must be flat, mixed or a tile type ({', '.join(TILE_TYPES)}), got {cfg['kind']!r}"
        )
    props = {k: float(v) for k, v in cfg["proportions"].items() if float(v) > 0}
    for k in props:
        if k not in TILE_TYPES:
            raise ValueError(f"terrain.proportions.{k}: unknown tile type; types: {', '.join(TILE_TYPES)}")
    total = sum(props.values())
    cum, out = 0.0, []
    edges = []
    for k, v in props.items():
        cum += v / total
        edges.append((cum, k))
    for j in range(ncol):
        u = (j + 0.5) / ncol
        out.append(next(k for e, k in edges if u <= e + 1e-9))
    return out


@dataclass
class TerrainGrid:
    """The ground of a run: ``field`` (None = MuJoCo plane), tile centres, and fast height queries."""

    field: HeightField | None
    tile_size: float
    num_levels: int
    col_types: list[str]
    centers: np.ndarray  # (num_levels, num_cols, 2) x/y of each tile's centre
    platform_z: np.ndarray  # (num_levels, num_cols) spawn-platform heights

    @property
    def num_cols(self) -> int:
        return len(self.col_types)

    def type_at(self, x: np.ndarray, y: np.ndarray) -> list[str]:
        """The tile type under each world point (1-D arrays); "border" outside the grid, "flat" on a plane,
        "non-finite" for a NaN or infinite point."""
        x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        finite = np.isfinite(x) & np.isfinite(y)  # a blown-up simulation's trunk is nowhere
        if self.field is None:
            return ["flat" if ok else "non-finite" for ok in finite]
        half = self.tile_size / 2
        x, y = np.where(finite, x, 0.0), np.where(finite, y, 0.0)
        col = np.floor((y - self.centers[0, 0, 1] + half) / self.tile_size).astype(np.int64)
        lvl = np.floor((x - self.centers[0, 0, 0] + half) / self.tile_size).astype(np.int64)
        inside = (col >= 0) & (col < self.num_cols) & (lvl >= 0) & (lvl < self.num_levels)
        names = [self.col_types[c] if ok else "border" for c, ok in zip(col, inside, strict=True)]
        return [n if ok else "non-finite" for n, ok in zip(names, finite, strict=True)]

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ground height under world points (any shape), bilinear between the height field's vertices."""
        if self.field is None:
            return np.zeros(np.broadcast_shapes(np.shape(x), np.shape(y)))
        h = self.field.heights
        n = h.shape[0]
        spacing = self.field.size / (n - 1)
        u = np.clip((np.asarray(x) + self.field.size / 2) / spacing, 0, n - 1 - 1e-9)
        v = np.clip((np.asarray(y) + self.field.size / 2) / spacing, 0, n - 1 - 1e-9)
        i0, j0 = v.astype(np.int64), u.astype(np.int64)  # row from y, column from x
        fv, fu = v - i0, u - j0
        return (1 - fv) * ((1 - fu) * h[i0, j0] + fu * h[i0, j0 + 1]) + fv * (
            (1 - fu) * h[i0 + 1, j0] + fu * h[i0 + 1, j0 + 1]
        )


def build_terrain(cfg: dict, leg_length: float, rng: np.random.Generator) -> TerrainGrid:
    """The terrain of ``cfg`` (the [terrain] table) for a robot of this leg length."""
    if cfg["kind"] == "flat":
        return TerrainGrid(None, float(cfg["tile_size"]), 1, ["flat"], np.zeros((1, 1, 2)), np.zeros((1, 1)))
    tile, res = float(cfg["tile_size"]), float(cfg["resolution"])
    levels, types = int(cfg["num_levels"]), column_types(cfg)
    n_tile = int(round(tile / res))
    n_border = int(round(float(cfg["border"]) / res))
    side_tiles = max(levels, len(types))  # HeightField is square: pad the shorter side with flat ground
    n = side_tiles * n_tile + 2 * n_border + 1
    heights = np.zeros((n, n))
    size = (n - 1) * res
    centers = np.zeros((levels, len(types), 2))
    platform = np.zeros((levels, len(types)))
    for lv in range(levels):
        d = lv / max(levels - 1, 1)
        for col, kind in enumerate(types):
            h = make_tile(kind, d, n_tile, cfg, leg_length, rng)
            r0, c0 = n_border + col * n_tile, n_border + lv * n_tile  # rows = y = column index, cols = x = level
            heights[r0 : r0 + n_tile, c0 : c0 + n_tile] = h
            centers[lv, col] = (c0 + n_tile / 2) * res - size / 2, (r0 + n_tile / 2) * res - size / 2
            platform[lv, col] = h[n_tile // 2, n_tile // 2]
    return TerrainGrid(HeightField(heights, size), tile, levels, types, centers, platform)


class Curriculum:
    """Per-env (level, column) on the grid, moved by legged_gym's rule at each reset."""

    def __init__(self, grid: TerrainGrid, cfg: dict, num_envs: int, rng: np.random.Generator) -> None:
        self.grid, self.rng = grid, rng
        self.enabled = bool(cfg["curriculum"]) and grid.field is not None
        top = min(int(cfg["max_init_level"]), grid.num_levels - 1)
        self.levels = rng.integers(0, top + 1, size=num_envs) if grid.field is not None else np.zeros(num_envs, int)
        self.cols = np.arange(num_envs) % grid.num_cols
        col_type = np.asarray(grid.col_types)[self.cols]  # each env's terrain type (its column never changes)
        self.on_type = {t: col_type == t for t in dict.fromkeys(col_type.tolist())}  # envs per type, built once
        self.jitter = float(cfg["spawn_jitter"])
        self.up_ratio, self.down_ratio = float(cfg["curriculum_up"]), float(cfg["curriculum_down"])
        self.min_path = float(cfg["curriculum_min_path"])

    def update(
        self, ids: np.ndarray, walked: np.ndarray, commanded: np.ndarray, fell: np.ndarray | None = None
    ) -> None:
        """Move ``ids`` up one level after an episode that walked at least ``curriculum_up`` x its commanded path
        without falling, down after a fall or after walking less than ``curriculum_down`` x it; episodes commanded
        less than ``curriculum_min_path`` (standing) move only down, by a fall.

        ``walked``: the episode's progress along its commands (velocity along each command, integrated);
        ``commanded``: the commanded path length. Why not legged_gym's distance from the spawn point: commands change
        direction every 4-8 s, so an episode that tracked every command well can end near where it started.
        """
        if not self.enabled or len(ids) == 0:
            return
        fell = np.zeros(len(ids), dtype=bool) if fell is None else np.asarray(fell, dtype=bool)
        asked = commanded >= self.min_path
        up = asked & (walked >= self.up_ratio * commanded) & ~fell
        down = (fell | (asked & (walked < self.down_ratio * commanded))) & ~up
        lv = self.levels[ids] + up.astype(int) - down.astype(int)
        top = lv >= self.grid.num_levels
        lv[top] = self.rng.integers(0, self.grid.num_levels, size=int(top.sum()))
        self.levels[ids] = np.maximum(lv, 0)

    def spawn(self, ids: np.ndarray) -> np.ndarray:
        """Spawn points (len(ids), 3): tile centre + jitter in x/y, z = the ground there."""
        c = self.grid.centers[self.levels[ids], self.cols[ids]]
        xy = c + self.rng.uniform(-self.jitter, self.jitter, size=(len(ids), 2))
        z = self.grid.height_at(xy[:, 0], xy[:, 1])
        return np.column_stack([xy, z])

    @property
    def mean_level(self) -> float:
        return float(self.levels.mean())

    def mean_level_by_type(self) -> dict[str, float]:
        """The mean level of the envs on each terrain type (types with no env are left out): the overall mean
        hides which terrain holds a run back (a blind policy may climb slopes and stay low on stairs or gaps)."""
        return {t: float(self.levels[envs].mean()) for t, envs in self.on_type.items()}
