#!/usr/bin/python3
"""Makes tests/data/a2m_lie_fk_golden.npy with Debian's python3-torch.

An independent re-implementation of Action2Motion's LieSkeleton.forward_kinematics
(lie/pose_lie.py): each chain starts from the identity, accumulates exp maps of
its joints' Lie parameters and places each joint at R @ (bone length * raw offset)
from its chain predecessor. Bone lengths come from the first frame of one fixed
HumanAct12 clip. Only the first 4 sequences are kept.

Run: /usr/bin/python3 scripts/dev/make_lie_golden.py ../shared
"""
import sys
from pathlib import Path

import numpy as np
import torch

SHARED = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared")
REFERENCE_CLIP = "P01G01R01F0001T0064A0101.npy"
KEEP = 4

CHAINS = [[0, 1, 4, 7, 10], [0, 2, 5, 8, 11], [0, 3, 6, 9, 12, 15], [9, 13, 16, 18, 20, 22], [9, 14, 17, 19, 21, 23]]
RAW_OFFSETS = np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, -1, 0],
                        [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1],
                        [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0],
                        [0, -1, 0]], dtype=np.float64)


def exp_map(v):
    """Rodrigues: (B, 3) -> (B, 3, 3)."""
    theta = v.norm(dim=1, keepdim=True).clamp_min(1e-12)
    k = v / theta
    zero = torch.zeros_like(k[:, 0])
    K = torch.stack([zero, -k[:, 2], k[:, 1], k[:, 2], zero, -k[:, 0], -k[:, 1], k[:, 0], zero], 1).view(-1, 3, 3)
    eye = torch.eye(3, dtype=v.dtype).expand_as(K)
    s = torch.sin(theta)[:, :, None]
    c = torch.cos(theta)[:, :, None]
    return eye + s * K + (1 - c) * K @ K


def main():
    parents = [0] * 24
    parents[0] = -1
    for chain in CHAINS:
        for j in range(1, len(chain)):
            parents[chain[j]] = chain[j - 1]
    reference = torch.from_numpy(np.load(SHARED / "data/HumanAct12" / REFERENCE_CLIP)[0])  # (24, 3)
    lengths = torch.zeros(24, dtype=torch.float64)
    for j in range(1, 24):
        lengths[j] = (reference[j] - reference[parents[j]]).norm()
    translation = lengths[:, None] * torch.from_numpy(RAW_OFFSETS)

    lie = torch.from_numpy(np.load(SHARED / "data/action2motion-samples/lie_motion_joints30000.npy")[:KEEP])
    lie = lie.double().reshape(-1, 24, 3)  # row 0: root translation, rows 1..23: Lie parameters
    joints = torch.zeros_like(lie)
    joints[:, 0] = lie[:, 0]
    for chain in CHAINS:
        R = torch.eye(3, dtype=torch.float64).expand(lie.shape[0], 3, 3)
        for i in range(1, len(chain)):
            R = R @ exp_map(lie[:, chain[i]])
            joints[:, chain[i]] = (R @ translation[chain[i]][:, None]).squeeze(-1) + joints[:, chain[i - 1]]
    out = joints.reshape(KEEP, 60, 72).float().numpy()
    target = Path(__file__).resolve().parents[2] / "tests/data/a2m_lie_fk_golden.npy"
    np.save(target, out)
    print(f"wrote {target} {out.shape}")


if __name__ == "__main__":
    main()
