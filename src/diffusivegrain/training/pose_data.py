"""Pose labels of a converted HDF5 file for the pose-output models (GRAIN heads, Pose-Diffusion).

Labels come from the images (the converter's vision poses, ``frames/robot`` and ``frames/obstacles``).
The acting body's pose is ``samples/action_pose``: the robot's image pose, or on manipulator data
the bar's pose, which stands in for the robot. Obstacles of I_t keep their order (slots 0..N-1);
their next positions are tracked into I_{t+1} by the gated Hungarian matcher (``GATE_MM``); a slot
whose obstacle is lost there is masked, as are the empty slots N..4.

Items (``images=True``, GRAIN): ``state`` (1,H,W), ``action`` (3,H,W) as ``DepthActionDataset``,
plus ``robot_target`` (3,), ``robot_valid``, ``obstacles`` (5,2) mm, ``obstacle_present`` (5,),
``obstacle_target`` (5,2), ``obstacle_valid`` (5,). ``images=False`` (Pose-Diffusion):
``state`` = the pose condition (``pose_condition``), ``target`` and ``mask`` for ``target_kind``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from ..datasets import DepthActionDataset
from ..datasets.h5io import SampleReader
from ..geometry import pose_delta
from ..predictors.pose_diffusion import pose_condition
from ..predictors.poses import GATE_MM, MAX_OBSTACLES, MOVE_SCALE_MM, TURN_SCALE_RAD, track_obstacles


class PoseDataset(Dataset):
    def __init__(self, h5_path: str | Path, split: str | None, images: bool = True, normalizer=None,
                 target_kind: str = "obstacles"):
        self.path, self.images, self.target_kind = str(h5_path), images, target_kind
        reader = SampleReader(h5_path)  # a converted file, or an augmented one (references + stamps)
        try:
            f, src = reader.f, reader.src
            n_all = int(f.attrs["n_samples"])
            idx = np.arange(n_all) if split is None else f[f"splits/{split}"][()].astype(np.int64)
            rows = idx if reader.source_sample is None else reader.source_sample[idx]  # rows of the source
            fr_robot, fr_obs, fr_n = src["frames/robot"][()], src["frames/obstacles"][()], src["frames/n_obstacles"][()]
            s_f, n_f = src["samples/state_frame"][()][rows], src["samples/next_frame"][()][rows]
            self.action_id = src["samples/action_id"][()][rows].astype(np.int64)
            pose0 = src["samples/action_pose"][()][rows].astype(np.float64)
            # an augmented file's obstacles are the stamped ones, the same in I_t and I_t+1
            stamped = None if reader.source_sample is None else f["samples/obstacles"][()][idx]
        finally:
            reader.close()
        m = len(idx)
        self.robot = pose0.astype(np.float32)
        self.robot_target = np.zeros((m, 3), np.float32)
        self.robot_valid = np.zeros(m, bool)
        self.obstacles = np.zeros((m, MAX_OBSTACLES, 2), np.float32)
        self.present = np.zeros((m, MAX_OBSTACLES), bool)
        self.obstacle_target = np.zeros((m, MAX_OBSTACLES, 2), np.float32)
        self.obstacle_valid = np.zeros((m, MAX_OBSTACLES), bool)
        scale = np.array([MOVE_SCALE_MM, MOVE_SCALE_MM, TURN_SCALE_RAD])
        for j, (s, t) in enumerate(zip(s_f, n_f)):
            p1 = fr_robot[t]
            if np.isfinite(pose0[j]).all() and np.isfinite(p1).all():
                self.robot_target[j] = np.clip(pose_delta(pose0[j], p1) / scale, -1, 1)
                self.robot_valid[j] = True
            if stamped is not None:
                ref = stamped[j][np.isfinite(stamped[j]).all(axis=1)][:MAX_OBSTACLES].astype(np.float64)
                k, lab = len(ref), list(ref)
            else:
                k = min(int(fr_n[s]), MAX_OBSTACLES)
                ref = fr_obs[s][:k].astype(np.float64)
                lab, _ = track_obstacles(list(map(tuple, ref)), list(map(tuple, fr_obs[t][:int(fr_n[t])])), GATE_MM)
            self.obstacles[j, :k], self.present[j, :k] = ref, True
            for i, q in enumerate(lab):
                if q is not None:
                    self.obstacle_target[j, i] = np.clip((q - ref[i]) / MOVE_SCALE_MM, -1, 1)
                    self.obstacle_valid[j, i] = True
        self.img = DepthActionDataset(h5_path, split, with_mm=False, normalizer=normalizer) if images else None

    def __len__(self) -> int:
        return len(self.action_id)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        out = {"robot_target": torch.from_numpy(self.robot_target[i]), "robot_valid": torch.tensor(self.robot_valid[i]),
               "obstacles": torch.from_numpy(self.obstacles[i]), "obstacle_present": torch.from_numpy(self.present[i]),
               "obstacle_target": torch.from_numpy(self.obstacle_target[i]),
               "obstacle_valid": torch.from_numpy(self.obstacle_valid[i]), "action_id": torch.tensor(self.action_id[i])}
        if self.images:
            it = self.img[i]
            out.update(state=it["state"], action=it["action"])
            return out
        out["state"] = pose_condition(torch.from_numpy(self.robot[i:i + 1]), out["obstacles"][None],
                                      out["obstacle_present"][None], out["action_id"][None])[0]
        if self.target_kind == "robot":
            out["target"], out["mask"] = out["robot_target"], out["robot_valid"].float().expand(3)
        else:
            out["target"] = out["obstacle_target"].flatten()
            out["mask"] = out["obstacle_valid"].float().repeat_interleave(2)
        return out
