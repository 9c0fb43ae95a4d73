"""How a simulated run unfolds: determinism, tumbles, resets, the wall reflex
(paper, Section 4.1: "If the robot tumbled, it was ... automatically returned
to an upright position at the same location and two epochs following this
event were discarded. A reflex for backing up from the walls was built in.")."""

import numpy as np
import pytest

from collect.agents import FixedAgent, RandomAgent
from collect.gait_table import STARTS
from collect.grounds import GroundError, load_arena, load_grounds
from collect.runner import PuppySim, RunConfig, run_epochs
from puppy_data.schema import EPOCH_DURATION_NS, EventKind


def samples(results):
    return [(r.gait, r.t_ns, r.sensors, r.truth, r.events) for r in results]


def same(a, b):
    for (ga, ta, sa, tra, ea), (gb, tb, sb, trb, eb) in zip(a, b, strict=True):
        assert ga == gb and ea == eb and np.array_equal(ta, tb)
        for name in sa:
            assert np.array_equal(sa[name], sb[name]), name
        for name in tra:
            assert np.array_equal(tra[name], trb[name]), name


def run(ground, seed, agent_seed, n=6):
    sim = PuppySim(ground, seed=seed)
    return samples(run_epochs(sim, RandomAgent(list(sim.gaits), seed=agent_seed), n))


@pytest.mark.parametrize("ground", ["foil", "styrofoam"])
def test_the_same_seeds_give_bit_identical_samples(ground):
    same(run(ground, 3, 4), run(ground, 3, 4))


def test_another_agent_seed_gives_another_gait_sequence():
    a, b = run("foil", 0, 0, n=8), run("foil", 0, 1, n=8)
    assert [x[0] for x in a] != [x[0] for x in b]


def test_the_styrofoam_bumps_come_from_the_run_seed_and_stay_below_3_cm():
    ground, arena = load_grounds()["styrofoam"], load_arena()
    first, again, other = (PuppySim(ground, seed=s).puppy.heights for s in (5, 5, 6))
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    assert 0.02 < first.max() <= ground.bumps.height_max_m
    assert first.shape[0] == round(arena.size_m / ground.bumps.cell_m) + 1


def test_epochs_follow_each_other_without_gaps():
    sim = PuppySim("foil", seed=0)
    results = list(run_epochs(sim, FixedAgent("crawl"), 3))
    assert [r.epoch for r in results] == [0, 1, 2]
    assert [int(r.t_ns[0]) for r in results] == [0, EPOCH_DURATION_NS, 2 * EPOCH_DURATION_NS]
    for r in results:
        starts = [e for e in r.events if e.kind == EventKind.EPOCH_START]
        assert len(starts) == 1 and starts[0].gait == r.gait and starts[0].t_ns == r.t_ns[0]


# In the open, behaviours are asserted from collect.gait_table's STARTS (away from the walls, each
# tilted a little), since one trajectory's exact outcome changes with any MuJoCo release.
#: Starts along the east wall: (y m, heading offset rad) beside each case's distance and heading.
WALL_STARTS = ((0.0, 0.0), (-4.0, 0.1), (5.0, -0.1))


def _yaw(truth, i):
    q = {c: truth[f"quat_{c}"][i] for c in "wxyz"}
    return np.arctan2(2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2))


@pytest.mark.parametrize("ground", ["foil", "rubber"])
@pytest.mark.parametrize("x, y, yaw, roll, pitch", STARTS[:3])
def test_a_tumble_is_seen_on_acc_z_then_the_robot_is_reset_upright_and_two_epochs_discarded(ground, x, y, yaw,
                                                                                           roll, pitch):
    sim = PuppySim(ground, seed=0)
    sim.put_down(x, y, yaw, roll=np.pi + roll, pitch=pitch)  # on its back
    results = list(run_epochs(sim, FixedAgent("bound_forwards"), 4))
    kinds = [{e.kind for e in r.events} for r in results]

    tumble = next(e for e in results[0].events if e.kind == EventKind.TUMBLE)
    assert tumble.t_ns == results[0].t_ns[-1]
    assert tumble.info["acc_z_mean_m_s2"] < RunConfig().tumble_acc_z_max_g * 9.81
    assert tumble.info["truth_agrees"] and tumble.info["up_z"] < 0

    assert EventKind.RESET in kinds[1] and EventKind.DISCARDED in kinds[1]
    assert EventKind.DISCARDED in kinds[2] and EventKind.RESET not in kinds[2]
    assert not kinds[3] & {EventKind.DISCARDED, EventKind.TUMBLE, EventKind.RESET}

    # upright again, at the same place and heading
    before, after = results[0], results[1]
    q = {c: after.truth[f"quat_{c}"][0] for c in "wxyz"}
    assert 1 - 2 * (q["x"] ** 2 + q["y"] ** 2) > 0.9
    assert after.truth["pos_x"][0] == pytest.approx(before.truth["pos_x"][-1], abs=0.02)
    assert after.truth["pos_y"][0] == pytest.approx(before.truth["pos_y"][-1], abs=0.02)
    assert _yaw(after.truth, 0) == pytest.approx(yaw, abs=0.05)


@pytest.mark.parametrize("ground", ["foil", "cardboard", "rubber"])
def test_walking_upright_is_not_a_tumble(ground):
    # The detector (acc_z over the epoch's last second, as the paper) never
    # flags a robot that stands by the truth, and flags every fall, in its
    # epoch or, for a fall late in the epoch, in the next one. The gaits
    # themselves tip over now and then (crawl in a few of 100 epochs on the
    # sticky grounds, docs/gaits.md), so a fall may happen, but rarely.
    false_alarms, missed, flagged, n = [], [], 0, 0
    for gait in ("bound_forwards", "crawl", "pace", "walk"):
        for x, y, yaw, roll, pitch in STARTS:
            sim = PuppySim(ground, seed=0)
            sim.put_down(x, y, yaw, roll=roll, pitch=pitch)
            epochs = []
            for r in run_epochs(sim, FixedAgent(gait), 4):
                q = {c: r.truth[f"quat_{c}"][-1] for c in "wxyz"}
                epochs.append((r.has(EventKind.TUMBLE), 1 - 2 * (q["x"] ** 2 + q["y"] ** 2) < sim.config.tumble_up_z_max))
            false_alarms += [(gait, e) for e, (tumble, fallen) in enumerate(epochs) if tumble and not fallen]
            missed += [(gait, e) for e, (tumble, fallen) in enumerate(epochs[:-1])
                       if fallen and not (tumble or epochs[e + 1][0])]
            flagged += sum(tumble for tumble, _ in epochs)
            n += len(epochs)
    assert not false_alarms and not missed, (false_alarms, missed)
    assert flagged <= 0.1 * n


@pytest.mark.parametrize("distance, yaw, reflex_gait", [
    (0.2, 0.0, "trot_backwards"),  # facing the wall, close: back up
    (0.4, 0.5, "bound_left"),  # facing it, the wall to the right: turn left, away from it
    (0.4, -0.5, "bound_right"),
    (0.3, np.pi, "bound_forwards"),  # back to the wall: walk away
    (0.3, 1.7, "bound_left"),  # along the wall, a little away from it: turn further away first
])
def test_near_a_wall_the_reflex_moves_the_robot_away_and_the_epoch_is_kept(distance, yaw, reflex_gait):
    for y, offset in WALL_STARTS:
        sim = PuppySim("foil", seed=0)
        half = sim.arena.half_m
        sim.put_down(half - distance, y, yaw + offset)  # near the east wall
        first = list(run_epochs(sim, FixedAgent("crawl"), 1))[0]
        reflex = next(e for e in first.events if e.kind == EventKind.REFLEX)
        assert first.gait == reflex_gait and reflex.info["agent_gait"] == "crawl"
        assert reflex.info["wall_distance_m"] < RunConfig().reflex_wall_distance_m
        assert not first.has(EventKind.DISCARDED)
        _, _, turn = first.motion()
        if reflex_gait in ("bound_left", "bound_right"):
            # the heading turned away from the wall's normal (heading 0), by some degrees
            assert abs(yaw + offset + turn) > abs(yaw + offset) + np.radians(5), (y, offset)
        else:
            assert first.truth["pos_x"][-1] < first.truth["pos_x"][0] - 0.03, (y, offset)  # away from the wall


def test_a_backup_that_gets_nowhere_is_followed_by_a_turn_away_from_the_wall():
    # On styrofoam trot_backwards hardly moves: backing up alone kept a robot at its wall for ever.
    # Facing the east wall 0.15 m from it, at several places, headings (both sides of the normal) and
    # terrains (a seed is a styrofoam surface).
    poses = ((7.0, -0.94), (2.0, 0.8), (0.0, 0.3))
    starts = [(seed, y, yaw) for seed in (0, 1) for y, yaw in poses]
    n, freed, stuck_gaits = 30, 0, []
    config = RunConfig()
    for seed, y, yaw in starts:
        sim = PuppySim("styrofoam", seed=seed)
        half = sim.arena.half_m
        sim.put_down(half - 0.15, y, yaw)
        results = list(run_epochs(sim, FixedAgent("crawl"), n))
        reflex = [next((e.info for e in r.events if e.kind == EventKind.REFLEX), None) for r in results]
        assert results[0].gait == config.reflex_gait_backup and not reflex[0]["stuck"]
        stuck_gaits += [r.gait for r, info in zip(results, reflex) if info and info["stuck"]]
        # free: beyond the reflex's reach and left to the agent for 5 epochs in a row
        freed += any(all(info is None for info in reflex[i:i + 5])
                     and half - results[i].truth["pos_x"][-1] > config.reflex_wall_distance_m
                     for i in range(n - 5))
    # every backup that got nowhere was followed by a turn (or, heading away already, a walk), never another
    assert len(stuck_gaits) >= len(starts)
    assert set(stuck_gaits) <= {config.reflex_gait_turn_left, config.reflex_gait_turn_right, config.reflex_gait_away}
    # and most robots got away from the wall within a minute (turning is slow on this ground)
    assert freed >= len(starts) // 2, f"{freed} of {len(starts)} got away"


@pytest.mark.parametrize("y, offset", [(-8.0, 0.15), (-5.0, 0.0), (0.0, 0.05)])
def test_a_robot_walking_along_a_wall_is_turned_away_from_it_and_left_to_its_agent(y, offset):
    # Walking away at a shallow angle once kept a robot beside the wall, in the reflex, for 146 epochs.
    sim = PuppySim("foil", seed=0)
    half = sim.arena.half_m
    sim.put_down(half - 0.3, y, np.pi / 2 + offset)  # the east wall to its right, heading along it
    results = list(run_epochs(sim, FixedAgent("bound_forwards"), 20))
    reflex = [r.has(EventKind.REFLEX) for r in results]
    # turned away first, then walked off: 2-3 epochs (walking off at 3 degrees took 11)
    assert reflex[0] and sum(reflex) <= 5 and not any(reflex[5:])
    assert half - results[-1].truth["pos_x"][-1] > 2.0


def test_far_from_the_walls_the_agent_chooses():
    sim = PuppySim("foil", seed=0)
    results = list(run_epochs(sim, FixedAgent("turn_left"), 2))
    assert [r.gait for r in results] == ["turn_left", "turn_left"]
    assert not any(r.has(EventKind.REFLEX) for r in results)


def test_the_agent_sees_every_epoch_and_progress_is_reported():
    seen, reported = [], []

    class Recorder(FixedAgent):
        def next_gait(self, result):
            seen.append(result.epoch)
            return super().next_gait(result)

    sim = PuppySim("foil", seed=0)
    list(run_epochs(sim, Recorder("walk"), 3, on_epoch=lambda r: reported.append(r.epoch)))
    assert seen == reported == [0, 1, 2]


def test_an_unknown_ground_is_refused_with_the_catalog():
    with pytest.raises(GroundError, match="foil"):
        PuppySim("ice")


def test_a_user_ground_file_adds_grounds(tmp_path):
    user = tmp_path / "grounds.toml"
    user.write_text("[grounds.ice]\nfriction = 0.1\n")
    sim = PuppySim("ice", grounds_file=user)
    assert sim.model.geom_friction[sim.model.geom("ground").id, 0] == pytest.approx(0.1)
    assert set(load_grounds(user)) == {"foil", "styrofoam", "cardboard", "rubber", "ice"}
