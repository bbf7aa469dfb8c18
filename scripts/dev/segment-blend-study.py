#!/usr/bin/env python3
"""How the Action2Motion classifier reads a 60-frame segment whose last 15 frames blend into the
next action's first pose: the design `generate --actions` does not use (its transitions have frames
of their own, docs/model.md), measured to choose it.

For every ordered pair of actions (A, B), 5 pairs of unconstrained samples: A's 60 frames with
their last 15 mixed, by smoothstep weights on joint positions, towards B's first pose placed where
A ends (on the same floor); B as sampled. Prints the accuracy on A's blended windows and B's own.

  PYTHONPATH=build/python /usr/bin/python3 scripts/dev/segment-blend-study.py \\
      --data ../shared/data/HumanAct12 \\
      --classifier ../shared/models/action2motion/action_recognition_model_humanact12.tar \\
      --recognizer models/recognizer/humanact12_coarse [--model DIR]
"""
import argparse
import importlib.util
import os

import numpy as np
import posegen

spec = importlib.util.spec_from_file_location("control_study", os.path.join(os.path.dirname(__file__), "..", "control-study.py"))
control_study = importlib.util.module_from_spec(spec)
spec.loader.exec_module(control_study)

WINDOW, BLEND, PER_PAIR = 60, 15, 5

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--data", required=True)
parser.add_argument("--classifier", required=True)
parser.add_argument("--recognizer", required=True)
parser.add_argument("--model", default=None)
args = parser.parse_args()
model = posegen.Model(args.model)
evaluator = posegen.Evaluator(args.data, args.classifier, args.recognizer)
classes = len(model.actions)
x = np.arange(1, BLEND + 1) / (BLEND + 1)
weights = (x * x * (3 - 2 * x))[None, :, None, None]
blended, own, blended_labels, own_labels = [], [], [], []
for index, (a, b) in enumerate((a, b) for a in range(classes) for b in range(classes) if a != b):
    first = model.generate(a, count=PER_PAIR, frames=WINDOW, seed=1000 + index)
    second = model.generate(b, count=PER_PAIR, frames=WINDOW, seed=5000 + index)
    shift = first[:, -1, 0] - second[:, 0, 0]  # across the ground onto A's last root
    shift[:, 1] = first[..., 1].max((1, 2)) - second[..., 1].max((1, 2))  # the same floor (y down)
    second = second + shift[:, None, None, :]
    first[:, -BLEND:] = (1 - weights) * first[:, -BLEND:] + weights * second[:, :1]
    blended.append(first)
    own.append(second)
    blended_labels += [a] * PER_PAIR
    own_labels += [b] * PER_PAIR
print("segment with its last 15 frames blended:", control_study.accuracy(evaluator, np.concatenate(blended), blended_labels))
print("the next segment as sampled:", control_study.accuracy(evaluator, np.concatenate(own), own_labels))
