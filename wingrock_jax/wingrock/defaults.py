"""Model names and nominal oscillator values, importable without JAX (the command line reads
them to build its parsers, so that ``wingrock --help`` and argument errors answer at once)."""

MODEL_NAMES = ("lateral", "augmented")  # the keys of :data:`wingrock_jax.wingrock.models.MODELS`
NOMINAL_OMEGA = 4.8  # oscillator frequency ω [rad/s]
NOMINAL_DELTA = 0.2  # oscillator damping δ [1/s]
NOMINAL_EPS = 1.0  # coupling ε [1/(rad·s)]
OSCILLATOR = ("omega", "delta", "eps")  # the oscillator's parameter names, as in WingRockParams
