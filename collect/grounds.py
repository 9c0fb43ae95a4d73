"""The ground catalog, the arena and the mixed arenas, loaded from TOML, and the bumpy terrain.

A ground is a Coulomb friction coefficient and optionally a field of smooth
bumps (a height field drawn from the run seed). The built-in catalog is
``collect/data/grounds.toml``; a user's TOML file of the same form is merged
over it. A *mixed arena* (:class:`ArenaLayout`) lays the floor of the walled
arena out in square tiles of named grounds; the built-in ones are
``collect/data/arenas.toml``, and a user's ground file may add ``[arenas.NAME]``
tables of the same form. Lengths in m.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from puppy_data import libm
from puppy_data.errors import PuppyError
from puppy_data.schema import check_name, layout_tile

from collect.gaits import is_number

GROUNDS_FILE = Path(__file__).parent / "data" / "grounds.toml"
ARENAS_FILE = Path(__file__).parent / "data" / "arenas.toml"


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


class ArenaLayout(NamedTuple):
    """A mixed arena: the walled arena's floor as square tiles of named grounds.

    Attributes
    ----------
    name : str
        The layout's name (``quadrants``); a run on it carries this name as its ``ground``.
    tile_m : float
        Side of a tile, m; the tiles exactly cover the arena.
    tiles : tuple of tuple of Ground
        Rows from north (largest y) to south, each from west (smallest x) to
        east: as the layout reads on a map, and as it is written in the file.
    """

    name: str
    tile_m: float
    tiles: tuple[tuple[Ground, ...], ...]

    @property
    def grounds(self) -> list[Ground]:
        """Every ground of the layout, once each, in the order they first appear."""
        return list({g.name: g for row in self.tiles for g in row}.values())

    def tile_of(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(row, column) of the tile under each point (x, y) in m (:func:`puppy_data.schema.layout_tile`)."""
        return layout_tile(self._asdict(), x, y)

    def grounds_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The name of the ground under each point (x, y) in m, an array of str."""
        names = np.array([[g.name for g in row] for row in self.tiles])
        row, col = self.tile_of(x, y)
        return names[row, col]

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable parameters (for run metadata): the tiles by name and every ground's parameters."""
        return {"arena": self.name, "tile_m": self.tile_m, "tiles": [[g.name for g in row] for row in self.tiles],
                "grounds": {g.name: g.to_dict() for g in self.grounds}}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ArenaLayout:
        """The layout :meth:`to_dict` described (for replaying a run from its metadata)."""
        grounds = {name: Ground(name, float(p["friction"]), Bumps(**p["bumps"]) if p.get("bumps") else None)
                   for name, p in d["grounds"].items()}
        return cls(d["arena"], float(d["tile_m"]), tuple(tuple(grounds[n] for n in row) for row in d["tiles"]))


def load_arenas(user_file: str | Path | None = None) -> dict[str, ArenaLayout]:
    """The built-in mixed arenas, with the ``[arenas]`` of ``user_file`` merged over them.

    Tiles name grounds of the catalog (with ``user_file``'s); a user's layout
    must cover the arena (:func:`load_arena`, with ``user_file``'s ``[arena]``)
    exactly, and a built-in one that does not (the user's arena
    has another size) is left out. No arena may share a name with a ground
    (a run's ``ground`` names one or the other).
    """
    grounds = load_grounds(user_file)
    arena = load_arena(user_file)
    layouts: dict[str, ArenaLayout] = {}
    for name, entry in _load(ARENAS_FILE).get("arenas", {}).items():
        layout = _parse_layout(name, entry, grounds, str(ARENAS_FILE))
        if _covers(layout, arena):
            layouts[name] = layout
    if user_file is not None:
        for name, entry in _load(Path(user_file)).get("arenas", {}).items():
            layouts[name] = _parse_layout(name, entry, grounds, str(user_file))
            if not _covers(layouts[name], arena):
                raise GroundError(user_file, f"arena {name!r}: its tiles span {len(entry['tiles'][0]) * entry['tile_m']:g}"
                                             f" by {len(entry['tiles']) * entry['tile_m']:g} m; the arena is "
                                             f"{arena.size_m:g} m square")
    return layouts


def _covers(layout: ArenaLayout, arena: Arena) -> bool:
    """Whether the layout's tiles cover the arena exactly."""
    return all(abs(n * layout.tile_m - arena.size_m) < 1e-9 for n in (len(layout.tiles), len(layout.tiles[0])))


def _parse_layout(name: str, entry: Mapping[str, Any], grounds: Mapping[str, Ground], source: str) -> ArenaLayout:
    where = f"arena {name!r}"
    try:
        check_name("arena", name)
    except ValueError as err:
        raise GroundError(source, f"{where}: {err}") from err
    if name in grounds:
        raise GroundError(source, f"{where}: a ground has that name; name the arena otherwise")
    tile, tiles = entry.get("tile_m"), entry.get("tiles")
    if not is_number(tile) or not tile > 0:
        raise GroundError(source, f"{where}: needs tile_m = <side of a tile in m, > 0>")
    if (not isinstance(tiles, list) or not tiles or not all(isinstance(r, list) and r for r in tiles)
            or len({len(r) for r in tiles}) != 1):
        raise GroundError(source, f"{where}: tiles must be a list of rows of ground names, all rows as long")
    unknown = sorted({g for r in tiles for g in r if g not in grounds})
    if unknown:
        raise GroundError(source, f"{where}: unknown ground {', '.join(map(str, unknown))}; "
                                  f"the catalog has {', '.join(grounds)}")
    return ArenaLayout(name, float(tile), tuple(tuple(grounds[g] for g in r) for r in tiles))


def load_floor(name: str, user_file: str | Path | None = None) -> Ground | ArenaLayout:
    """The ground or the mixed arena of that name (the catalogs, with ``user_file``'s)."""
    grounds = load_grounds(user_file)
    if name in grounds:
        return grounds[name]
    arenas = load_arenas(user_file)
    if name in arenas:
        return arenas[name]
    raise GroundError(None, f"unknown ground {name!r}; the catalog has {', '.join(grounds)}, "
                            f"and the mixed arenas {', '.join(arenas)}")


def bump_heights(bumps: Bumps, size_m: float, rng: np.random.Generator, margin_m: float = 0.0) -> np.ndarray:
    """Height field of random Gaussian bumps over a square of side ``size_m``, m.

    Returns an (n, n) array; row i is y = y0 + i*cell, column j is
    x = x0 + j*cell from the square's south-west corner (MuJoCo's
    height-field layout). Overlapping bumps take the higher one, so heights
    stay within [0, height_max_m]. The bumps' centres keep ``margin_m`` from
    the square's edges (a tile of a mixed arena keeps its bumps whole, so
    that its edge meets the next tile's flat floor at height 0).
    """
    n = int(round(size_m / bumps.cell_m)) + 1
    cell = size_m / (n - 1)
    heights = np.zeros((n, n))
    inner = max(size_m - 2 * margin_m, 0.0)
    count = rng.poisson(bumps.density_per_m2 * inner**2)
    centres = (margin_m + rng.uniform(0, inner, size=(count, 2))) / cell  # in cells
    peaks = rng.uniform(bumps.height_min_m, bumps.height_max_m, size=count)
    radii = rng.uniform(bumps.radius_min_m, bumps.radius_max_m, size=count) / cell
    for (cx, cy), h, r in zip(centres, peaks, radii):
        reach = int(np.ceil(3 * r))  # beyond 3 sigma a bump is < 1% of its height
        i0, i1 = max(int(cy) - reach, 0), min(int(cy) + reach + 2, n)
        j0, j1 = max(int(cx) - reach, 0), min(int(cx) + reach + 2, n)
        dy = (np.arange(i0, i1) - cy)[:, None]
        dx = (np.arange(j0, j1) - cx)[None, :]
        np.maximum(heights[i0:i1, j0:j1], h * libm.exp(-(dx**2 + dy**2) / (2 * r**2)), out=heights[i0:i1, j0:j1])
    return heights
