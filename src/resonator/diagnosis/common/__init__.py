"""What the sweep and the time-series diagnoses share: the vocabulary of effects (names, labels,
sentences, separating measurements) and the model-free noise of smooth curves.

Layers: ``_noise`` is a kernel (numba, float64 arrays); ``vocabulary`` is data.
"""
