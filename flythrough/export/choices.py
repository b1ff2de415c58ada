"""What a dataset can be asked for: its kinds, normal formats and split; plain Python, so ``render --help`` and
argument parsing import no numpy."""

from __future__ import annotations

import math

from flythrough.errors import InputError

#: Dataset layouts ``render --dataset`` writes.
DATASETS = ("nerfstudio", "instant-ngp")
#: File formats of the world-space normal pass.
NORMAL_FORMATS = ("png", "npy")


def parse_split(text: str) -> tuple[float, float, float]:
    """``"0.8,0.1,0.1"`` -> (train, val, test) fractions, each >= 0, summing to 1."""
    try:
        parts = tuple(float(part) for part in text.split(","))
    except ValueError:
        parts = ()
    if len(parts) != 3 or not all(math.isfinite(p) and p >= 0 for p in parts) or abs(sum(parts) - 1) > 1e-6:
        raise InputError(f"--split {text!r}: expected three fractions train,val,test >= 0 summing to 1, "
                         f"e.g. 0.8,0.1,0.1")
    return parts
