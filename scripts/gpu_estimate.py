"""Print the device and a time estimate for the paper size before scripts/paper_gpu.sh runs it.

Capture and convert scale from the paper-size run measured on 2 CPU cores (capture: 435 trials,
39,925 frames in 1,024.9 s; convert: the 4,312 frames of the action pairs in 85 s, about 51 frames/s). Training is timed here: a few steps of the
paper-size f_e and f_r (params.yaml, size paper) on synthetic tensors, on this machine's device.
"""
from __future__ import annotations

import argparse
import os
import time

import torch

from diffusivegrain.config import load_params
from diffusivegrain.predictors import EnvPredictor, EnvPredictorConfig, Normalizer, RobotPredictor, RobotPredictorConfig

CAPTURE_S_2CORES, FRAMES, CONVERT_FPS_2CORES = 1024.9, 4_312, 51.0
TRAIN_SAMPLES = {"env": 24_240 * 0.8, "robot": 8_460 * 0.8}  # paper-size frames (consecutive pairs), 80 % train


def samples_per_s(kind: str, section: dict, res: int, device: torch.device, steps: int) -> float:
    norm = Normalizer((-40.0, 120.0), (-120.0, 120.0))
    if kind == "env":
        model = EnvPredictor(EnvPredictorConfig(unet=dict(section["unet"]), diffusion=dict(section["diffusion"])), norm)
    else:
        model = RobotPredictor(RobotPredictorConfig(unet=dict(section["unet"]), loss=section.get("loss", "mse")), norm)
    model.to(device).train()
    bs = int(section["train"]["batch_size"])
    opt = torch.optim.AdamW(model.parameters(), lr=1e-5)
    batch = {"state": torch.rand(bs, 1, res, res, device=device) * 2 - 1,
             "action": torch.rand(bs, 3, res, res, device=device) * 2 - 1,
             "target": torch.rand(bs, 1, res, res, device=device) * 2 - 1}
    amp = device.type == "cuda" and section["train"].get("amp", True)
    for i in range(steps + 3):  # 3 warm-up steps
        if i == 3:
            if device.type == "cuda":
                torch.cuda.synchronize()
            t0 = time.perf_counter()
        with torch.autocast(device.type, enabled=amp):
            loss = model(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return steps * bs / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--gpus", type=int, default=max(torch.cuda.device_count(), 1))
    ap.add_argument("--steps", type=int, default=10)
    a = ap.parse_args()
    params = load_params(a.params)
    if params["size"] != "paper":
        raise SystemExit(f"gpu_estimate: error: {a.params}: size is not paper (scripts/paper_gpu.sh sets it)")
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    name = torch.cuda.get_device_name(0) if device.type == "cuda" else "CPU"
    cores = os.cpu_count() or 1
    print(f"device: {name} x {a.gpus if device.type == 'cuda' else 0}, {cores} CPU cores, torch {torch.__version__}")
    workers = params["capture"].get("workers", "auto")
    capture = CAPTURE_S_2CORES * 2 / (cores if workers == "auto" else int(workers))
    convert = FRAMES / (CONVERT_FPS_2CORES * min(cores, int(params["convert"].get("workers", 2))) / 2)
    print(f"estimate: capture {capture / 60:.0f} min, convert {convert / 60:.0f} min (scaled from 2 cores)")
    res = int(params["convert"]["resolution"])
    total = capture + convert
    for kind, stage in (("env", "train_env"), ("robot", "train_robot")):
        sps = samples_per_s(kind, params[stage], res, device, a.steps)
        t = params[stage]["train"]["epochs"] * TRAIN_SAMPLES[kind] / (sps * a.gpus)
        total += t
        print(f"estimate: {stage} {sps:.1f} samples/s per device at {res}x{res} -> "
              f"{params[stage]['train']['epochs']} epochs in {t / 3600:.1f} h on {a.gpus} device(s)")
    print(f"estimate: total about {total / 3600:.1f} h before the evaluation and policy stages")


if __name__ == "__main__":
    main()
