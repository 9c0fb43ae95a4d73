"""puppy_models: the models of puppy-smc, above the data layer and below the producers and the studies.

- :mod:`.features` -- the paper's ten features per epoch (Section 3.2);
- :mod:`.quantizer` -- their two-level quantization (a scikit-learn transformer);
- :mod:`.value` -- the robot's internal value of an epoch (Section 3.4);
- :mod:`.esmc` -- the eSMC Markov model, its file format and its learner (Sections 3.3, 3.4).

What a dataset derives from its runs is defined here and cached by
:class:`puppy_data.dataset.Dataset` (``dataset.epochs(derived=[EPOCH_FEATURES,
EPOCH_VALUES])``). Importing this package loads neither scikit-learn (only
:mod:`.quantizer` does) nor a simulator.
"""
