import pytest
import torch

from predictors.synthetic import SyntheticDataset


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)


@pytest.fixture(scope="session")
def env_ds():
    return SyntheticDataset(8, 32, "env", seed=1)


@pytest.fixture(scope="session")
def robot_ds():
    return SyntheticDataset(8, 32, "robot", seed=2)
