"""Benchmark f_e / f_r: training samples/s, sampling latency per image, U-Net evals per planner step.

    .venv/bin/python benchmarks/bench_predictors.py --quick          # a few minutes on 2 CPU cores
    .venv/bin/python benchmarks/bench_predictors.py --paper-res 400  # full paper architecture + size

Sampling latency is measured per U-Net evaluation at batch B (one denoising step), then multiplied
by the sampler's step count; ``--full-sample`` also times one complete fast-sampler run.
Paper-size (400x400) models are measured at small batch only where memory/time allow.
"""
from __future__ import annotations

import argparse
import json
import time

import torch

from diffusivegrain.predictors import (DiffusionConfig, EnvPredictor, EnvPredictorConfig, Normalizer, RobotPredictor,
                                       RobotPredictorConfig, UNetConfig, paper_env_unet, paper_robot_unet)
from diffusivegrain.predictors.unet import count_parameters

NORM = Normalizer((-20.0, 60.0), (-30.0, 30.0))
# Default-size architectures (keep in sync with params.yaml sizes.default)
DEFAULT_ENV = UNetConfig(5, 1, 8, [1, 2, 4, 8, 16], 1, 0.1, 32, "relu")
DEFAULT_ROBOT = UNetConfig(4, 1, 8, [1, 2, 4, 8], 2, 0.1, None, "relu")
ACTIONS, HORIZON = 6, 4


def planner_candidates(actions: int = ACTIONS, horizon: int = HORIZON) -> int:
    """Predictor calls per planner step for exhaustive search: 6 + 36 + 216 + 1296 = 1554."""
    return sum(actions ** k for k in range(1, horizon + 1))


def _batch(b: int, res: int) -> dict[str, torch.Tensor]:
    return {"state": torch.rand(b, 1, res, res) * 2 - 1, "action": torch.rand(b, 3, res, res) * 2 - 1,
            "target": torch.rand(b, 1, res, res) * 0.2 - 0.1}


def _time(fn, reps: int, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def train_rate(p, res: int, batch: int, reps: int) -> float:
    opt = torch.optim.AdamW(p.parameters(), lr=1e-5)
    b = _batch(batch, res)
    p.train()

    def step():
        opt.zero_grad(set_to_none=True)
        p.compute_loss(b).backward()
        opt.step()
    return batch / _time(step, reps)


@torch.no_grad()
def eval_time(p, res: int, batch: int, reps: int) -> float:
    """Seconds for one U-Net evaluation at this batch."""
    p.eval()
    b = _batch(batch, res)
    if p.kind == "env":
        x = torch.cat([b["target"], b["state"], b["action"]], 1)
        t = torch.full((batch,), 10)
        return _time(lambda: p.diffusion.unet(x, t), reps)
    return _time(lambda: p.delta(b["state"], b["action"]), reps)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--res", type=int, default=96, help="default-size resolution")
    ap.add_argument("--paper-res", type=int, default=400)
    ap.add_argument("--fast-steps", type=int, default=10)
    ap.add_argument("--big-batch", type=int, default=256)
    ap.add_argument("--paper-batches", type=int, nargs="*", default=[1], help="batches tried for paper size")
    ap.add_argument("--train-batch", type=int, default=16)
    ap.add_argument("--full-sample", action="store_true")
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--json", type=str, default=None)
    a = ap.parse_args()
    reps = 2 if a.quick else 5
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, device cpu")
    cands = planner_candidates()
    steps = {"ddpm": 150, f"ddim{a.fast_steps}": a.fast_steps}
    print(f"planner step (exhaustive {ACTIONS}^1..{ACTIONS}^{HORIZON}): {cands} candidate states; "
          + ", ".join(f"f_e {k}: {cands * s:,} U-Net evals" for k, s in steps.items()) + f"; f_r: {cands:,} evals")
    rows = []
    setups = [("default", "env", DEFAULT_ENV, a.res, [1, a.big_batch], [1, a.train_batch]),
              ("default", "robot", DEFAULT_ROBOT, a.res, [1, a.big_batch], [1, a.train_batch])]
    if not a.skip_paper:
        setups += [("paper", "env", paper_env_unet(), a.paper_res, a.paper_batches, [1]),
                   ("paper", "robot", paper_robot_unet(), a.paper_res, a.paper_batches, [1])]
    for size, kind, ucfg, res, eval_batches, train_batches in setups:
        p = (EnvPredictor(EnvPredictorConfig(ucfg, DiffusionConfig()), NORM) if kind == "env"
             else RobotPredictor(RobotPredictorConfig(ucfg), NORM))
        n_par = count_parameters(p) / 1e6
        for tb in train_batches:
            r = train_rate(p, res, tb, 1 if size == "paper" else reps)
            rows.append(dict(size=size, model=kind, res=res, params_M=round(n_par, 2), what="train", batch=tb,
                             samples_per_s=round(r, 2)))
            print(json.dumps(rows[-1]))
        for eb in eval_batches:
            try:
                t = eval_time(p, res, eb, 1 if (size == "paper" or eb > 32) else reps)
            except RuntimeError as e:  # out of memory
                print(f"{size} {kind} batch {eb}: not measured ({str(e)[:80]})")
                continue
            row = dict(size=size, model=kind, res=res, params_M=round(n_par, 2), what="eval", batch=eb,
                       s_per_unet_eval=round(t, 4), ms_per_image_per_eval=round(1e3 * t / eb, 3))
            if kind == "env":
                for k, s in steps.items():
                    row[f"s_per_image_{k}"] = round(t * s / eb, 4)
                    if eb == a.big_batch:
                        row[f"planner_step_s_{k}"] = round(cands * s * t / eb, 1)
            elif eb == a.big_batch:
                row["planner_step_s"] = round(cands * t / eb, 2)
            rows.append(row)
            print(json.dumps(row))
        if a.full_sample and kind == "env" and size == "default":
            b = _batch(1, res)
            t0 = time.perf_counter()
            p.eval()
            p.predict_normalized(b["state"], b["action"], sampler="ddim", num_inference_steps=a.fast_steps, seed=0)
            print(f"full ddim{a.fast_steps} sample, batch 1: {time.perf_counter() - t0:.3f} s")
        del p
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
