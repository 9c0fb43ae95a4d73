"""The eSMC model (:mod:`.model`), its file format (:mod:`.modelfile`) and its learner (:mod:`.learner`).

Hoffmann et al. (2012), Sections 3.3 and 3.4; ``docs/esmc.md`` gives the
reading of the paper these modules implement.
"""

from .learner import DEFAULT_CALIBRATION_EPOCHS, Decision, EsmcLearner, replay_epochs
from .model import (
    AO,
    DEFAULT_SELECTION,
    MAX_HISTORY,
    SELECTIONS,
    ActionRecord,
    EsmcError,
    EsmcModel,
    Expected,
    ao_pairs,
    bit_weights,
    context_of,
    pack_bits,
    unpack_bits,
)
from .modelfile import FORMAT_NAME, FORMAT_VERSION

__all__ = ["AO", "ActionRecord", "DEFAULT_CALIBRATION_EPOCHS", "DEFAULT_SELECTION", "Decision", "EsmcError",
           "EsmcLearner", "EsmcModel", "Expected", "FORMAT_NAME", "FORMAT_VERSION", "MAX_HISTORY", "SELECTIONS",
           "ao_pairs", "bit_weights", "context_of", "pack_bits", "replay_epochs", "unpack_bits"]
