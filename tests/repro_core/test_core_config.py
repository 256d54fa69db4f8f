"""repro_core.config: the generator check shared by every seeded function."""

import numpy as np
import pytest

from repro_core.config import require_generator


def test_require_generator_accepts_generators_only():
    g = np.random.default_rng(0)
    assert require_generator(g) is g and require_generator(None, optional=True) is None
    with pytest.raises(TypeError, match="seed: expected a numpy.random.Generator"):
        require_generator(3, "seed")
    with pytest.raises(TypeError, match="rng: expected None or a numpy.random.Generator"):
        require_generator(np.random.RandomState(0), optional=True)
