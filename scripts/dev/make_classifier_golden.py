#!/usr/bin/python3
"""Makes the classifier goldens in tests/data with Debian's python3-torch.

Loads the published Action2Motion classifiers with torch.load, runs
GRU(72, 128, 2) -> last step -> Linear(128, 30) -> tanh -> Linear(30, C)
on fixed inputs with a zero initial hidden state, and saves inputs, features
and logits; and the coarse classifier's predictions on Action2Motion's own 20
samples exactly as the file holds them (no re-centring), which
`posegen evaluate --motions ... --h0 zero --predictions` must reproduce.

Run: /usr/bin/python3 scripts/dev/make_classifier_golden.py ../shared
"""
import sys
from pathlib import Path

import numpy as np
import torch

SHARED = Path(sys.argv[1] if len(sys.argv) > 1 else "../shared")
OUT = Path(__file__).resolve().parents[2] / "tests/data"


def run(state, motions):
    classes = state["linear2.weight"].shape[0]
    gru = torch.nn.GRU(72, 128, 2)
    gru.load_state_dict({k[len("recurrent."):]: v for k, v in state.items() if k.startswith("recurrent.")})
    linear1 = torch.nn.Linear(128, 30)
    linear1.load_state_dict({"weight": state["linear1.weight"], "bias": state["linear1.bias"]})
    linear2 = torch.nn.Linear(30, classes)
    linear2.load_state_dict({"weight": state["linear2.weight"], "bias": state["linear2.bias"]})
    with torch.no_grad():
        x = motions.permute(1, 0, 2)  # (T, B, 72)
        out, _ = gru(x, torch.zeros(2, x.shape[1], 128))
        features = torch.tanh(linear1(out[-1]))
        return features, linear2(features)


def main():
    generator = torch.Generator().manual_seed(7)
    inputs = torch.randn(5, 60, 72, generator=generator) * 0.3
    inputs[:, 0, :3] = 0
    np.save(OUT / "classifier_golden_inputs.npy", inputs.numpy())
    for name, file in [("coarse", "action_recognition_model_humanact12.tar"),
                       ("fine", "action_recognition_model_humanact12_fineG.tar")]:
        checkpoint = torch.load(SHARED / "models/action2motion" / file, map_location="cpu")
        features, logits = run(checkpoint["model"], inputs)
        np.save(OUT / f"classifier_golden_{name}_features.npy", features.numpy())
        np.save(OUT / f"classifier_golden_{name}_logits.npy", logits.numpy())
        print(name, features.shape, logits.shape)
        if name == "coarse":
            samples = torch.from_numpy(np.load(SHARED / "data/action2motion-samples/joints_motion_joints500000.npy"))
            _, sample_logits = run(checkpoint["model"], samples.float())
            predictions = sample_logits.argmax(1)
            np.save(OUT / "a2m_samples_raw_zero_h0_predictions.npy", predictions.numpy())
            print("a2m samples, raw file, zero h0:", predictions.tolist())


if __name__ == "__main__":
    main()
