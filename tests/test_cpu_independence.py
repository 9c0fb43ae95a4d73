"""One seed, the same samples on every CPU: the code that decides samples calls none of numpy's
functions whose float64 values depend on the CPU's vector width (puppy_data.libm says why)."""

import numpy as np
import pytest

from collect.agents import EsmcAwareAgent
from collect.runner import PuppySim, run_epochs
from puppy_data import libm

#: numpy's float64 functions with AVX-512 loops of their own (numpy's SVML and AVX512F sources),
#: whose last bit can differ from the C library's on a CPU with AVX-512.
CPU_DEPENDENT = ("sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
                 "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p",
                 "cbrt", "power")


@pytest.fixture
def cpu_dependent_numpy_refused(monkeypatch):
    def refuse(name):
        def call(*args, **kwargs):
            raise AssertionError(f"np.{name} decides samples; its float64 values depend on the CPU "
                                 "(AVX-512 or not): use puppy_data.libm or math")
        return call

    for name in CPU_DEPENDENT:
        monkeypatch.setattr(np, name, refuse(name))


@pytest.mark.parametrize("seed", [0, 1])
def test_a_run_on_a_bumpy_mixed_arena_calls_no_cpu_dependent_numpy_function(seed, recognizer_file,
                                                                             cpu_dependent_numpy_refused):
    # The checkerboard's bumpy tiles are made with the simulator, every epoch's targets and motion are
    # computed, and the ground-aware agent's recogniser updates its belief after each.
    sim = PuppySim("checkerboard", seed=seed)
    agent = EsmcAwareAgent(list(sim.gaits), seed=seed, calibration_epochs=5, recognizer=str(recognizer_file))
    results = list(run_epochs(sim, agent, 12))
    assert len(results) == 12
    assert np.isclose(agent.learner.filter_.posterior_.sum(), 1.0)


def test_libm_gives_math_values_in_the_arrays_shape():
    import math

    x = np.linspace(-3.0, 3.0, 12).reshape(3, 4)
    for ours, theirs in ((libm.sin, math.sin), (libm.exp, math.exp)):
        got = ours(x)
        assert got.shape == (3, 4) and got.dtype == np.float64
        assert got.tolist() == [[theirs(v) for v in row] for row in x.tolist()]
    assert libm.log(np.float64(math.e)).shape == () and libm.log(math.e) == 1.0
