"""Each gait of the simulator moves the way its name says (paper, Section 3.1).

Measured in the trunk's heading frame at the start of each epoch, from the
truth channels, over a few epochs of one gait on each flat ground, from
several start poses (``collect.gait_table.STARTS``, each tilted a little so
that they are different trajectories): a gait must move as named over all of
them and from all but at most one. The first epoch (starting from rest) is
left out.
"""

import numpy as np
import pytest

from collect.adapt_gait import FLAT_GROUNDS, MIN_FORWARD_M, MIN_TURN_RAD  # the adaptation rule's thresholds
from collect.agents import FixedAgent
from collect.gait_table import STARTS  # start poses away from the walls
from collect.gaits import GaitError, load_gaits
from collect.runner import PuppySim, run_epochs
from puppy_data.schema import EventKind

from conftest import assert_one_line_error, puppy

EPOCHS = 5

# name -> (which motion, sign): forward displacement (m) or heading change (rad)
EXPECTED = {
    "bound_forwards": ("forward", +1),
    "crawl": ("forward", +1),
    "pace": ("forward", +1),
    "walk": ("forward", +1),
    "trot_backwards": ("forward", -1),
    "bound_left": ("turn", +1),
    "turn_left": ("turn", +1),
    "bound_right": ("turn", -1),
    "turn_right": ("turn", -1),
}


@pytest.fixture(scope="module")
def walked():
    """ground -> gait -> one list of EpochResult per start (EPOCHS epochs of that gait from rest)."""
    out = {}
    for ground in FLAT_GROUNDS:
        sim = PuppySim(ground, seed=0)
        out[ground] = {}
        for gait in sim.gaits:
            out[ground][gait] = []
            for x, y, yaw, roll, pitch in STARTS:
                sim.put_down(x, y, yaw, roll=roll, pitch=pitch)
                out[ground][gait].append(list(run_epochs(sim, FixedAgent(gait), EPOCHS)))
    return out


def test_the_repertoire_is_the_papers_nine_gaits():
    assert set(load_gaits()) == set(EXPECTED)


def _moves_as_named(kind, sign, motion):
    """Why ``motion`` (rows: forward m, left m, turn rad per epoch) is not the named motion, or ''."""
    if kind == "forward":
        forward = sign * motion[:, 0].mean()
        if forward <= MIN_FORWARD_M:
            return f"{motion[:, 0].mean():+.3f} m/epoch forward"
        if forward <= abs(motion[:, 1].mean()):
            return f"drifts sideways ({motion[:, 1].mean():+.3f} m/epoch) more than it walks ({forward:.3f})"
        return ""
    turn = sign * motion[:, 2].mean()
    return "" if turn > MIN_TURN_RAD else f"{np.degrees(motion[:, 2].mean()):+.1f} deg/epoch"


@pytest.mark.parametrize("gait, ground", [(gait, ground) for gait in sorted(EXPECTED) for ground in FLAT_GROUNDS])
def test_each_gait_moves_the_way_its_name_says(walked, ground, gait):
    kind, sign = EXPECTED[gait]
    per_start = [np.array([r.motion() for r in results[1:]]) for results in walked[ground][gait]]
    overall = _moves_as_named(kind, sign, np.concatenate(per_start))
    assert not overall, f"{gait} on {ground}, over all starts: {overall}"
    failed = {start: why for start, motion in zip(STARTS, per_start) if (why := _moves_as_named(kind, sign, motion))}
    assert len(failed) <= 1, f"{gait} on {ground} from {len(failed)} of {len(STARTS)} starts: {failed}"


@pytest.mark.parametrize("ground", FLAT_GROUNDS)
def test_the_robot_stays_upright_most_of_the_time(walked, ground):
    epochs = [r for starts in walked[ground].values() for runs in starts for r in runs]
    tumbles = [r.gait for r in epochs if r.has(EventKind.TUMBLE)]
    assert len(tumbles) <= 0.1 * len(epochs), f"tumbles on {ground}: {tumbles}"


def test_a_user_gait_file_adds_and_overrides_gaits(tmp_path):
    user = tmp_path / "my_gaits.toml"
    user.write_text(
        "[gaits.stand]\nf = 1.0\nA = [0, 0, 0, 0]\nB = [0, 0, 0, 0]\nphi = [0, 0, 0, 0]\n"
        "[gaits.walk]\nf = 0.5\nA = [0.1, 0.1, 0.1, 0.1]\nB = [0, 0, 0, 0]\nphi = [0, 0.5, 0.5, 0]\n"
    )
    gaits = load_gaits(user)
    assert set(gaits) == set(EXPECTED) | {"stand"}
    assert gaits["walk"].f == 0.5 and gaits["crawl"] == load_gaits()["crawl"]


def test_a_gait_with_three_legs_is_refused(tmp_path):
    user = tmp_path / "bad.toml"
    user.write_text("[gaits.limp]\nf = 1.0\nA = [0, 0, 0]\nB = [0, 0, 0, 0]\nphi = [0, 0, 0, 0]\n")
    with pytest.raises(GaitError, match="A must be a list of 4") as info:
        load_gaits(user)
    assert info.value.path == str(user)
    user.write_text("[gaits.limp]\nf = 'fast'\nA = [0, 0, 0, 0]\nB = [0, 0, 0, 0]\nphi = [0, 0, 0, 0]\n")
    result = puppy("collect", "sim", "--ground", "foil", "--epochs", "1", "--gaits", user, "--out", tmp_path / "ds")
    assert_one_line_error(result, user, "gait 'limp': f must be a number >= 0 Hz (0: a held posture), got 'fast'")


def test_every_epoch_starts_at_phase_zero_of_its_gait():
    gait = load_gaits()["walk"]
    sim = PuppySim("foil", seed=0)
    results = list(run_epochs(sim, FixedAgent("walk"), 2))
    # t counts from each epoch's start; the target held during the 20 ms
    # after a sample is the gait's value at the period's end (as PuPy sends it).
    t_s = (results[1].t_ns - results[1].t_ns[0]) * 1e-9
    for k, leg in enumerate(("fl", "fr", "hl", "hr")):
        np.testing.assert_allclose(results[1].truth[f"hip_target_{leg}"], gait.targets(t_s + 0.02)[:, k])


def test_the_gait_table_measures_speed_turn_and_tumbles_from_every_start(tmp_path, capsys):
    import json

    from collect.gait_table import format_markdown, gait_motion, main
    from reproduce.doctables import TABLES

    ahead = gait_motion("foil", "bound_forwards", n_epochs=3)
    left = gait_motion("foil", "turn_left", n_epochs=3)
    assert ahead.n_epochs == 3 * len(STARTS) and ahead.tumbles_per_100 == 0
    assert ahead.forward_m_s > 0.05 and abs(ahead.turn_deg_s) < 2 and left.turn_deg_s > 1
    user = tmp_path / "candidates.toml"
    user.write_text("[gaits.slow_bound]\nf = 1.0\nA = [0.28, 0.28, 0.33, 0.33]\nB = [-0.23, -0.23, -0.37, -0.37]\n"
                    "phi = [0.0, 0.0, 0.5, 0.5]\n")
    main(["--epochs", "2", "--gaits", str(user), "--out", str(tmp_path / "table.json")])
    printed = capsys.readouterr().out
    table = printed.splitlines()
    assert table[-3] == "| gait | foil | styrofoam | cardboard | rubber |"
    assert table[-1].startswith("| slow_bound | +") and table[-1].count("m/s") == 4
    # the JSON it wrote makes the docs' table of it: what the command printed, line for line
    record = json.loads((tmp_path / "table.json").read_text())
    assert record["epochs"] == 2 and list(record["table"]) == ["slow_bound"]
    assert "\n".join(TABLES["gait-motion"](record)) == printed.strip()
    assert format_markdown({"g": {"foil": ahead}}).splitlines()[-1].startswith(f"| g | {ahead.forward_m_s:+.3f} m/s")
    fallen = ahead._replace(forward_m_s=float("nan"), turn_deg_s=float("nan"), tumbles_per_100=100.0)
    assert format_markdown({"g": {"foil": fallen}}).splitlines()[-1] == "| g | no upright epoch, 100 |"
