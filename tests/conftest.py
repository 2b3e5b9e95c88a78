import numpy as np
import pytest

from ffsms_drake.model.parameters import FFSMSParameters


@pytest.fixture
def nominal():
    return FFSMSParameters.nominal()


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
