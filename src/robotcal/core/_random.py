"""Seeded random generators: every random draw of the library starts from an explicit seed."""

from __future__ import annotations

from typing import Any

import numpy as np

from robotcal.core._errors import DataError


def generator(seed: Any, what: str = "seed") -> np.random.Generator:
    """``np.random.default_rng(seed)``, or a DataError naming the parameter ``what`` for a seed numpy refuses.

    Parameters
    ----------
    seed : int, SeedSequence or Generator
        A non-negative integer (or what numpy's generators take).
    what : str
        The parameter's name, for the message (``seed``).
    """
    try:
        return np.random.default_rng(seed)
    except (TypeError, ValueError):
        raise DataError(f"{what}= must be a non-negative integer, got {seed!r}") from None
