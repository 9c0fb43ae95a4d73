"""The repertoire is PuPy's table as stored but for the rows the rule adapted (collect/data/gaits.toml)."""

import numpy as np
import pytest

from collect.adapt_gait import candidates, main
from collect.gaits import GAITS_FILE, load_gaits, read_gait_file

PUPY = read_gait_file(GAITS_FILE.parent / "pupy_gaits.toml")
#: repertoire gait -> PuPy's row (the paper's five real-robot gaits, then its four more)
ROWS = {"bound_forwards": "bound_1Hz", "bound_left": "bound_left_1Hz", "bound_right": "bound_right_1Hz",
        "crawl": "crawl_1Hz_SIM", "trot_backwards": "trot_back_1Hz_SIM", "turn_left": "turn_1_leg_left",
        "turn_right": "turn_1_leg_right", "pace": "pace_1Hz", "walk": "walk_1Hz"}
ADAPTED = {"walk"}


def _same(a, b):
    return a.f == b.f and all(np.allclose(getattr(a, k), getattr(b, k), atol=1e-3, rtol=0) for k in ("A", "B", "phi"))


@pytest.mark.parametrize("gait", sorted(ROWS))
def test_each_gait_is_pupys_row_or_a_candidate_of_the_rule(gait):
    ours, theirs = load_gaits()[gait], PUPY[ROWS[gait]]
    if gait not in ADAPTED:
        assert _same(ours, theirs)
    else:
        assert not _same(ours, theirs)
        assert any(_same(ours, c) for _, c in candidates(theirs))


def test_the_rules_candidates_start_with_the_row_itself_in_order_of_change():
    found = candidates(PUPY["walk_1Hz"])
    assert len(found) == 6 * 4 * 3 * 3 and found[0] == (0.0, PUPY["walk_1Hz"])
    changes = [c for c, _ in found]
    assert changes == sorted(changes) and changes[-1] == pytest.approx(0.5 + 0.3 + 0.1 + 0.3)


def test_an_unknown_row_is_refused_in_one_line(capsys):
    with pytest.raises(SystemExit):
        main(["no_such_row", "forward+"])
    assert "no row 'no_such_row'" in capsys.readouterr().err
