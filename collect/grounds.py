"""The ground catalog and the arena, loaded from TOML, and the bumpy terrain.

A ground is a Coulomb friction coefficient and optionally a field of smooth
bumps (a height field drawn from the run seed). The built-in catalog is
``collect/data/grounds.toml``; a user's TOML file of the same form is merged
over it. Lengths in m.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from puppy_data.errors import PuppyError
from puppy_data.schema import check_name

from collect.gaits import is_number

GROUNDS_FILE = Path(__file__).parent / "data" / "grounds.toml"


class GroundError(PuppyError, ValueError):
    """A ground catalog or ground name is not usable (a :class:`ValueError` too)."""


class Bumps(NamedTuple):
    """Randomly placed Gaussian bumps; heights and radii (std. dev.) in m,
    density in bumps per m^2, ``cell_m`` the height-field grid spacing."""

    height_min_m: float
    height_max_m: float
    radius_min_m: float
    radius_max_m: float
    density_per_m2: float
    cell_m: float


class Ground(NamedTuple):
    """A ground: its name, friction coefficient mu, and bumps (None when flat)."""

    name: str
    friction: float
    bumps: Bumps | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable parameters (for run metadata)."""
        d: dict[str, Any] = {"friction": self.friction}
        if self.bumps is not None:
            d["bumps"] = self.bumps._asdict()
        return d


class Arena(NamedTuple):
    """Square walled arena centred on the origin; sizes in m."""

    size_m: float
    wall_height_m: float
    wall_thickness_m: float
    wall_friction: float

    @property
    def half_m(self) -> float:
        """Distance from the centre to the inner face of each wall, m."""
        return self.size_m / 2


def _load(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise GroundError(path, f"cannot read the ground file: {getattr(err, 'strerror', None) or err}") from err


def _parse(name: str, entry: Mapping[str, Any], source: str) -> Ground:
    where = f"ground {name!r}"
    try:
        check_name("ground", name)
    except ValueError as err:
        raise GroundError(source, f"{where}: {err}") from err
    friction = entry.get("friction")
    if not is_number(friction) or not friction > 0:
        raise GroundError(source, f"{where}: needs friction = <mu > 0>")
    bumps = None
    if "bumps" in entry:
        try:
            bumps = Bumps(**{k: float(v) for k, v in entry["bumps"].items()})
        except (TypeError, ValueError, AttributeError) as err:
            raise GroundError(source, f"{where}: bumps needs exactly {', '.join(Bumps._fields)}, as numbers") from err
        if not (0 < bumps.height_min_m <= bumps.height_max_m and 0 < bumps.radius_min_m <= bumps.radius_max_m
                and bumps.density_per_m2 >= 0 and bumps.cell_m > 0):
            raise GroundError(source, f"{where}: bumps need 0 < min <= max for heights and radii, density >= 0, "
                                      "cell > 0")
    return Ground(name, float(entry["friction"]), bumps)


def load_grounds(user_file: str | Path | None = None) -> dict[str, Ground]:
    """The built-in ground catalog, with the grounds of ``user_file`` merged over it."""
    tables = [(GROUNDS_FILE, _load(GROUNDS_FILE))]
    if user_file is not None:
        tables.append((Path(user_file), _load(Path(user_file))))
    grounds: dict[str, Ground] = {}
    for path, table in tables:
        for name, entry in table.get("grounds", {}).items():
            grounds[name] = _parse(name, entry, str(path))
    return grounds


def load_arena(user_file: str | Path | None = None) -> Arena:
    """The arena of the built-in catalog, or of ``user_file`` if it has an ``[arena]`` table."""
    table = _load(GROUNDS_FILE)["arena"]
    if user_file is not None:
        table = {**table, **_load(Path(user_file)).get("arena", {})}
    try:
        return Arena(**{k: float(v) for k, v in table.items()})
    except (TypeError, ValueError) as err:
        raise GroundError(user_file or GROUNDS_FILE, f"[arena] needs exactly {', '.join(Arena._fields)}, "
                                                     "as numbers") from err


def bump_heights(bumps: Bumps, arena: Arena, rng: np.random.Generator) -> np.ndarray:
    """Height field of random Gaussian bumps over the arena, m.

    Returns an (n, n) array; row i is y = -half + i*cell, column j is
    x = -half + j*cell (MuJoCo's height-field layout). Overlapping bumps take
    the higher one, so heights stay within [0, height_max_m].
    """
    n = int(round(arena.size_m / bumps.cell_m)) + 1
    cell = arena.size_m / (n - 1)
    heights = np.zeros((n, n))
    count = rng.poisson(bumps.density_per_m2 * arena.size_m**2)
    centres = rng.uniform(0, arena.size_m, size=(count, 2)) / cell  # in cells
    peaks = rng.uniform(bumps.height_min_m, bumps.height_max_m, size=count)
    radii = rng.uniform(bumps.radius_min_m, bumps.radius_max_m, size=count) / cell
    for (cx, cy), h, r in zip(centres, peaks, radii):
        reach = int(np.ceil(3 * r))  # beyond 3 sigma a bump is < 1% of its height
        i0, i1 = max(int(cy) - reach, 0), min(int(cy) + reach + 2, n)
        j0, j1 = max(int(cx) - reach, 0), min(int(cx) + reach + 2, n)
        dy = (np.arange(i0, i1) - cy)[:, None]
        dx = (np.arange(j0, j1) - cx)[None, :]
        np.maximum(heights[i0:i1, j0:j1], h * np.exp(-(dx**2 + dy**2) / (2 * r**2)), out=heights[i0:i1, j0:j1])
    return heights
