"""Run under torchrun (2 CPU processes, Gloo): tiny f_r fit through the same fit() as single-process."""
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from predictors.common import tiny_robot  # noqa: E402
from predictors.synthetic import SyntheticDataset  # noqa: E402

from diffusivegrain.training.loop import TrainConfig, fit, setup_distributed  # noqa: E402

if __name__ == "__main__":
    out = Path(sys.argv[1])
    di = setup_distributed()
    torch.manual_seed(0)
    p = tiny_robot()
    ds = SyntheticDataset(8, 32, "robot", seed=2)
    h = fit(p, ds, ds, out, "h", TrainConfig(epochs=2, batch_size=2, lr=1e-3), dist_info=di)
    torch.save({k: v.clone() for k, v in p.state_dict().items()}, out / f"rank{di.rank}.pt")
    if di.is_main:
        assert [r["epoch"] for r in h] == [1, 2] and "val_loss" in h[-1]
    torch.distributed.destroy_process_group()
