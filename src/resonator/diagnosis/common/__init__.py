"""What the sweep and the time-series diagnoses share: the vocabulary of effects (names, labels,
sentences, separating measurements) and the model-free noise of smooth curves.

Roles (docs/architecture.md): all validated API; ``_noise`` works on plain numpy arrays, ``vocabulary``
and ``parameters`` are data.
"""
