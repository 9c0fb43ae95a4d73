"""The agents' registry: a new agent is one class and one registry line, and the collector calls only the
protocol (choices, decisions, checkpoints, parameters, attachments)."""

import orjson
import pytest

from collect.agents import AGENTS, AgentBase
from collect.collector import SimRunSpec, collect_run, logged_epochs
from puppy_data.dataset import Dataset
from puppy_data.schema import EventKind
from signals import make_run


class Alternating(AgentBase):
    """Two gaits in turn, starting with the option ``first``."""

    options = {"first": "walk"}

    @classmethod
    def run_id_suffix(cls, options):
        return f"-from-{options.get('first', 'walk')}"

    def __init__(self, gaits, *, seed=0, value_function=None, first="walk"):
        self.order = [first, "pace" if first != "pace" else "walk"]
        self.n = 0

    def first_gait(self):
        return self.order[0]

    def next_gait(self, result):
        self.n += 1
        return self.order[self.n % 2]

    def decision_info(self):
        return {"n": self.n}

    def checkpoint(self):
        return {"n": self.n}

    def parameters(self):
        return {"alternating": {"order": self.order}}

    def attachments(self):
        return {"note.json": orjson.dumps({"epochs": self.n})}


def test_a_registered_agent_runs_through_the_collector_by_its_protocol_alone(tmp_path, monkeypatch):
    monkeypatch.setitem(AGENTS, "alternating", Alternating)
    dataset = Dataset(tmp_path / "ds", create=True)
    spec = SimRunSpec("foil", 3, seed=0, agent="alternating", options={"first": "pace"})
    run_id, added = collect_run(spec, dataset.path)
    assert added and run_id == "sim-foil-alternating-s0-e3-from-pace"
    dataset.reload()
    meta = dataset.run_meta(run_id)
    assert meta.agent == "alternating" and meta.parameters["alternating"] == {"order": ["pace", "walk"]}
    assert dataset.epochs(run=run_id)["gait"].tolist() == ["pace", "walk", "pace"]
    decisions = [e.info for e in dataset.read_run(run_id).events if e.kind is EventKind.DECISION]
    assert decisions == [{"n": 1}, {"n": 2}, {"n": 3}]
    assert orjson.loads(dataset.attachments(run_id)["note.json"]) == {"epochs": 3}


def test_options_an_agent_does_not_take_are_refused_before_anything_is_simulated():
    with pytest.raises(ValueError, match="RandomAgent takes no option 'selection'"):
        SimRunSpec("foil", 3, seed=0, agent="random", options={"selection": "per-action"})
    with pytest.raises(ValueError, match="unknown selection"):
        SimRunSpec("foil", 3, seed=0, agent="esmc", options={"selection": "longest"})
    with pytest.raises(ValueError, match="calibration_epochs must be >= 1"):
        SimRunSpec("foil", 3, seed=0, agent="esmc", options={"calibration_epochs": 0})
    with pytest.raises(ValueError, match="unknown agent 'greedy'; choose from random, esmc"):
        SimRunSpec("foil", 3, seed=0, agent="greedy")


@pytest.mark.parametrize("name", sorted(AGENTS))
def test_every_registered_agent_resumes_from_its_checkpoint_as_if_never_stopped(name, recognizer_file):
    # the collector's --resume: a new agent restored from the checkpoint and the epochs so far
    # must go on choosing exactly as the one that ran on; what it records must be JSON
    if name == "dqn":
        pytest.importorskip("stable_baselines3", reason="the rl extra (scripts/setup test installs it)")
    epochs = logged_epochs(make_run(12, tumble_every=5))
    gaits = ["bound_forwards", "crawl", "pace", "walk"]
    short = {"calibration_epochs": 4, "learning_starts": 4,  # learning starts within the 12 epochs
             "recognizer": str(recognizer_file)}
    options = {k: v for k, v in short.items() if k in AGENTS[name].options}
    whole = AGENTS[name](gaits, seed=3, **options)
    choices, checkpoint = [whole.first_gait()], None
    for k, result in enumerate(epochs):
        choices.append(whole.next_gait(result))
        orjson.dumps(whole.decision_info())
        if k == 6:
            checkpoint = orjson.loads(orjson.dumps(whole.checkpoint()))
    orjson.dumps(whole.parameters())
    assert all(isinstance(v, bytes) for v in whole.attachments().values())
    resumed = AGENTS[name](gaits, seed=3, **options)
    resumed.restore(checkpoint, epochs[:7])
    assert [resumed.next_gait(r) for r in epochs[7:]] == choices[8:]
    assert set(choices) > {choices[0]}  # the choices vary, so the comparison means something


def test_an_agent_declares_its_flags_and_the_command_line_offers_them_with_no_table_of_its_own():
    from collect.agents import Agent, AgentFlag
    from collect.cli import agent_flags

    for name, cls in AGENTS.items():
        for member in ("options", "flags", "description", "packages", "check_options", "run_id_suffix"):
            assert (member in dir(Agent) or member in Agent.__annotations__) and hasattr(cls, member), (name, member)
        assert all(isinstance(f, AgentFlag) and f.option in cls.options for f in cls.flags), name
    offered = {f.flag for f in agent_flags()}
    assert offered == {f.flag for cls in AGENTS.values() for f in cls.flags}
    assert {"--calibration-epochs", "--selection", "--random-values"} <= offered


def test_the_ground_aware_agent_refuses_a_floor_with_a_ground_its_recogniser_has_no_model_of(recognizer_file):
    from collect.grounds import load_floor

    aware, options = AGENTS["esmc-aware"], {"recognizer": str(recognizer_file)}  # it knows foil and rubber
    with pytest.raises(ValueError) as refused:
        aware.check_floor(options, load_floor("checkerboard"))
    message = str(refused.value)
    assert message == (f"{recognizer_file}: the recognizer has no model of cardboard, styrofoam, grounds of the arena "
                       "checkerboard (it knows foil, rubber): fit it on runs of each ground the run walks")
    with pytest.raises(ValueError, match="no model of cardboard, the ground the run walks"):
        aware.check_floor(options, load_floor("cardboard"))
    aware.check_floor(options, load_floor("foil"))  # a ground it knows
    for name, cls in AGENTS.items():  # every other agent walks any floor
        if name != "esmc-aware":
            cls.check_floor({}, load_floor("checkerboard"))


def test_collect_refuses_the_ground_aware_agent_on_a_floor_its_recogniser_lacks_before_any_run(recognizer_file,
                                                                                                tmp_path):
    from conftest import assert_one_line_error, puppy

    result = puppy("collect", "sim", "--arena", "checkerboard", "--agent", "esmc-aware", "--option",
                   f"recognizer={recognizer_file}", "--epochs", "3", "--out", tmp_path / "ds")
    assert_one_line_error(result, recognizer_file, "no model of cardboard, styrofoam")
    assert not (tmp_path / "ds").exists()  # nothing was made
