"""Mixed arenas: patches of grounds as data, the floor MuJoCo gets, and the ground under the robot per epoch."""

import numpy as np
import pytest

from collect.agents import RandomAgent
from collect.grounds import GroundError, load_arena, load_arenas, load_floor, load_grounds
from collect.runner import PuppySim, run_epochs
from puppy_data.dataset import Dataset
from puppy_data.schema import EventKind

from conftest import assert_one_line_error, puppy

#: A small arena of 1-m strips, so that a few random epochs cross tiles.
STRIPS = """
[arena]
size_m = 3.0
wall_height_m = 0.3
wall_thickness_m = 0.1
wall_friction = 1.0

[arenas.strips]
tile_m = 1.0
tiles = [
    ["rubber", "styrofoam", "foil"],
    ["foil", "rubber", "styrofoam"],
    ["styrofoam", "foil", "rubber"],
]
"""


@pytest.fixture
def strips(tmp_path):
    path = tmp_path / "strips.toml"
    path.write_text(STRIPS)
    return path


def test_the_built_in_arenas_cover_the_arena_with_grounds_of_the_catalog():
    arenas, arena, grounds = load_arenas(), load_arena(), load_grounds()
    assert {"quadrants", "checkerboard"} <= set(arenas)
    for layout in arenas.values():
        assert len(layout.tiles) * layout.tile_m == arena.size_m == len(layout.tiles[0]) * layout.tile_m
        assert all(g == grounds[g.name] for row in layout.tiles for g in row)
    q = arenas["quadrants"]
    # rows run from north to south, columns from west to east
    got = q.grounds_at(np.array([-5.0, 5.0, -5.0, 5.0]), np.array([5.0, 5.0, -5.0, -5.0]))
    assert list(got) == ["foil", "cardboard", "styrofoam", "rubber"]
    c = arenas["checkerboard"]
    assert c.tile_m == 5.0 and len(c.tiles) == 5
    for r in range(5):  # no tile shares its ground with a neighbour
        for k in range(5):
            for dr, dk in ((0, 1), (1, 0)):
                if r + dr < 5 and k + dk < 5:
                    assert c.tiles[r][k] != c.tiles[r + dr][k + dk]


def test_each_tile_of_the_floor_has_its_grounds_friction_and_bumps(strips):
    import mujoco

    sim = PuppySim("strips", seed=0, grounds_file=strips)
    m, layout = sim.model, sim.layout
    grounds = load_grounds(strips)
    for r, row in enumerate(layout.tiles):
        for k, ground in enumerate(row):
            geom = m.geom(f"ground_{r}_{k}")
            assert geom.friction[0] == grounds[ground.name].friction
            # the tile lies where the layout says, and its top is the floor at z = 0
            assert layout.grounds_at(geom.pos[0:1], geom.pos[1:2])[0] == ground.name
            bumpy = geom.type[0] == mujoco.mjtGeom.mjGEOM_HFIELD
            assert bumpy == (ground.bumps is not None)
            if not bumpy:
                assert geom.pos[2] + geom.size[2] == pytest.approx(0.0)
    assert len(sim.puppy.height_fields) == 3


@pytest.mark.parametrize("seed", [0, 1])
def test_the_bumps_of_a_tile_stay_inside_it(seed):
    sim = PuppySim("checkerboard", seed=seed)
    fields = sim.puppy.height_fields
    assert len(fields) == 6  # the checkerboard's styrofoam tiles: 3 in each of 2 rows
    for _, _, size, heights in fields:
        assert size == 5.0 and 0.02 < heights.max() <= 0.03
        # level with the flat tiles at its edges: 3 radii out a bump is e^-4.5 (1.1%) of its height
        assert np.r_[heights[0], heights[-1], heights[:, 0], heights[:, -1]].max() <= np.exp(-4.5) * 0.03
    assert not np.array_equal(fields[0][3], fields[1][3])


def test_a_run_on_a_mixed_arena_says_per_epoch_which_ground_was_under_the_robot(strips):
    changes = 0
    for seed in range(3):
        sim = PuppySim("strips", seed=seed, grounds_file=strips)
        for result in run_epochs(sim, RandomAgent(list(sim.gaits), seed=seed), 12):
            (event,) = [e for e in result.events if e.kind is EventKind.GROUND]
            under = sim.layout.grounds_at(result.truth["pos_x"], result.truth["pos_y"])
            names, counts = np.unique(under, return_counts=True)
            assert event.t_ns == result.t_ns[-1]
            assert event.info["samples"] == dict(zip(names.tolist(), counts.tolist()))
            assert counts.max() == event.info["samples"][event.info["ground"]]
            assert event.info["changed"] == (len(names) > 1)
            changes += event.info["changed"]
    assert changes > 0  # random gaits on 1-m tiles cross some


def test_one_ground_runs_have_no_ground_events():
    sim = PuppySim("foil", seed=0)
    assert sim.layout is None
    assert not any(e.kind is EventKind.GROUND for r in run_epochs(sim, RandomAgent(list(sim.gaits)), 3)
                   for e in r.events)


def test_collect_sim_arena_stores_the_ground_under_each_epoch(tmp_path, strips):
    out = tmp_path / "ds"
    result = puppy("collect", "sim", "--arena", "strips", "--grounds", strips, "--epochs", "8", "--out", out,
                   "--quiet", "--seed", "1")
    assert result.returncode == 0, result.stderr
    dataset = Dataset(out)
    run_id = dataset.run_ids[0]
    meta = dataset.run_meta(run_id)
    assert meta.ground == "strips" and meta.parameters["ground"]["arena"] == "strips"
    assert "arenas" in meta.parameters["data_files_sha256"]
    epochs = dataset.epochs()
    assert (epochs["ground"] == "strips").all()
    samples = dataset.samples(columns=["epoch", "pos_x", "pos_y"])
    layout = load_arenas(strips)["strips"]
    for epoch, rows in samples.groupby("epoch"):
        names, counts = np.unique(layout.grounds_at(rows["pos_x"], rows["pos_y"]), return_counts=True)
        row = epochs.set_index("epoch").loc[epoch]
        assert counts[names == row["ground_under"]][0] == counts.max()
        assert row["ground_changed"] == (len(names) > 1)


@pytest.mark.parametrize("change, problem", [
    (("foil", "gravel"), "unknown ground gravel"),
    (("tile_m = 1.0", "tile_m = 0.5"), "its tiles span 1.5 by 1.5 m; the arena is 3 m square"),
    (("[arenas.strips]", "[arenas.foil]"), "a ground has that name"),
    (('    ["foil", "rubber", "styrofoam"],', '    ["foil", "rubber"],'), "all rows as long"),
])
def test_a_bad_arena_is_one_line_naming_the_file(tmp_path, change, problem):
    path = tmp_path / "bad.toml"
    path.write_text(STRIPS.replace(*change, 1))
    with pytest.raises(GroundError, match=problem):
        load_arenas(path)
    result = puppy("collect", "sim", "--arena", "all", "--grounds", path, "--epochs", "2", "--out", tmp_path / "ds")
    assert_one_line_error(result, path, problem)
    assert not (tmp_path / "ds").exists()


def test_an_unknown_floor_names_the_grounds_and_the_arenas(tmp_path):
    with pytest.raises(GroundError, match="the catalog has foil.*and the mixed arenas quadrants, checkerboard"):
        load_floor("gravel")
    result = puppy("collect", "sim", "--arena", "gravel", "--epochs", "2", "--out", tmp_path / "ds")
    assert result.returncode != 0 and "unknown arena gravel" in result.stderr


def test_a_mixed_arena_run_is_replayed_on_its_own_floor(tmp_path):
    from collect.collector import SimRunSpec, simulate_run
    from collect.render import _model_for
    from puppy_data.runfile import read_run

    spec = SimRunSpec("checkerboard", 2, seed=4)
    simulate_run(spec, tmp_path / "run.mcap")
    replayed = _model_for(read_run(tmp_path / "run.mcap"))
    simulated = PuppySim("checkerboard", seed=spec.seeds()[0]).puppy
    assert replayed.model.ngeom == simulated.model.ngeom
    np.testing.assert_array_equal(replayed.model.geom_friction, simulated.model.geom_friction)
    np.testing.assert_array_equal(replayed.model.hfield_data, simulated.model.hfield_data)


def test_the_analyses_find_the_same_tile_as_the_simulator():
    from puppy_data.schema import layout_tile as tile_of  # what the analyses call on a run's recorded layout

    rng = np.random.default_rng(0)
    x, y = rng.uniform(-13, 13, 500), rng.uniform(-13, 13, 500)  # some beyond the walls
    for layout in load_arenas().values():
        expected = layout.tile_of(x, y)
        got = tile_of(layout.to_dict(), x, y)
        assert all(np.array_equal(a, b) for a, b in zip(got, expected))
