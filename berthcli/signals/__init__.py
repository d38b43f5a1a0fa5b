"""Numerics of sampled signals, below the readers and the fits: the derivative of a noisy
channel with its window chosen from the data (:mod:`.derivative`), and how many times a rate is
the slope of its position (:mod:`.consistency`)."""
