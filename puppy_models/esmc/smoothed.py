"""An eSMC model's counts as a probability of any next action-observation pair.

The model's counts give P(ao(t+1) | c^h(t)) only for pairs seen after a
context; a likelihood of a held-out sequence needs a probability for every
pair. Each conditional is smoothed towards the next shorter context's
(interpolated Dirichlet smoothing, as in variable-order Markov models)::

    P_h(x | c_h) = (N(c_h, x) + alpha * P_{h-1}(x | c_{h-1})) / (N(c_h) + alpha)
    P_{-1}(x)    = (N(x) + 1) / (N + K)

with N(.) the model's counts (N(x): how often x followed any context), K the
number of possible pairs (gaits x 2^10) and h up to the longest history
available (at most the model's H). Used by the ground discrimination study
(:mod:`analyses.esmc_discrimination`) and the online ground recogniser
(:mod:`puppy_models.recognition`).
"""

from __future__ import annotations

import math

from .model import AO, EsmcModel, context_of

#: Smoothing weight: a context's own counts outweigh its shorter context's
#: distribution once it was met about this many times. On the paper-scale
#: random dataset 10 and 50 give within a point of each other; 1 costs 6
#: points at 3 epochs (the pair space is large, most long contexts are rare).
DEFAULT_ALPHA = 10.0


class SmoothedEsmc:
    """An EsmcModel's counts as a smoothed probability of any next pair (see the module docstring).

    Parameters
    ----------
    model : EsmcModel
        Fitted.
    n_pairs : int
        K, the number of possible pairs.
    alpha : float
        Weight of the shorter context's distribution.
    """

    def __init__(self, model: EsmcModel, n_pairs: int, alpha: float = DEFAULT_ALPHA):
        self.model = model
        self.alpha = alpha
        self.n_pairs = n_pairs
        self._unigram: dict[AO, int] = {}
        for nexts in model.transitions_[0].values():
            for ao, count in nexts.items():
                self._unigram[ao] = self._unigram.get(ao, 0) + count
        self._total = sum(self._unigram.values())
        self._context_totals = [{c: sum(n.values()) for c, n in level.items()} for level in model.transitions_]

    def log_prob(self, ao: AO, history: tuple[AO, ...]) -> float:
        """log P(ao | history), natural log; ``history`` oldest first (may be empty)."""
        p = (self._unigram.get(ao, 0) + 1.0) / (self._total + self.n_pairs)
        for h in range(min(len(history), self.model.max_history + 1)):
            context = context_of(history, h)
            total = self._context_totals[h].get(context)
            if total is None:
                break  # longer contexts were not seen either
            p = (self.model.transitions_[h][context].get(ao, 0) + self.alpha * p) / (total + self.alpha)
        return math.log(p)

    def log_likelihood(self, aos: tuple[AO, ...]) -> float:
        """log P of a sequence of pairs (oldest first)."""
        return sum(self.log_prob(ao, aos[:i]) for i, ao in enumerate(aos))


__all__ = ["DEFAULT_ALPHA", "SmoothedEsmc"]
