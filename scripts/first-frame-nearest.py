#!/usr/bin/python3
"""How often a first frame's nearest real first frame has the class asked for.

For real clips (leave one out: the nearest *other* clip's first frame) and for the first frames each
model generates per class, the nearest real first frame is found by the mean per-joint distance of
root-relative joints; the share whose nearest neighbour has the requested class measures how much
of the action the first pose carries. Uses the posegen Python module (Debian's python3).

  /usr/bin/python3 scripts/first-frame-nearest.py --data ../shared/data/HumanAct12 \
      --model proposed=models/proposed [--model a2m=RUN ...] [--count 100] [--seed 0] [--json OUT.json]
"""
import argparse
import json
import os
import re

import numpy as np

import posegen


def real_first_frames(data):
    frames, labels = [], []
    for name in sorted(os.listdir(data)):
        match = re.search(r"A(\d\d)\d\d\.npy$", name)
        if not match:
            continue
        clip = np.load(os.path.join(data, name))  # (T, 24, 3) metres
        frames.append(clip[0] - clip[0, :1])
        labels.append(int(match.group(1)) - 1)
    return np.stack(frames), np.array(labels)


def nearest(queries, references):
    """Index of the nearest reference for each query, by mean per-joint distance. (Q, J, 3), (R, J, 3)."""
    distances = np.linalg.norm(queries[:, None] - references[None], axis=-1).mean(-1)  # (Q, R)
    return distances, distances.argmin(1)


def summary(hits, labels, classes):
    return {"share": float(hits.mean()),
            "per_class": {classes[c]: float(hits[labels == c].mean()) for c in range(len(classes))}}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--model", action="append", default=[], help="NAME=RUN_DIR")
    parser.add_argument("--count", type=int, default=100, help="motions per class")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json")
    arguments = parser.parse_args()

    classes = posegen.actions()
    real, real_labels = real_first_frames(arguments.data)
    distances, _ = nearest(real, real)
    np.fill_diagonal(distances, np.inf)  # leave one out
    results = {"settings": {"data": arguments.data, "count_per_class": arguments.count, "seed": arguments.seed,
                            "distance": "mean per-joint distance of root-relative first-frame joints (m)",
                            "real_clips": len(real)},
               "real": summary(real_labels[distances.argmin(1)] == real_labels, real_labels, classes)}
    for item in arguments.model:
        name, path = item.split("=", 1)
        model = posegen.Model(path)
        first = np.concatenate([model.generate(c, arguments.count, frames=60, seed=arguments.seed + c)[:, 0]
                                for c in range(len(classes))]).astype(np.float64)
        first -= first[:, :1]
        labels = np.repeat(np.arange(len(classes)), arguments.count)
        _, index = nearest(first, real)
        results[name] = summary(real_labels[index] == labels, labels, classes)
        results[name]["model"] = {"path": path, "variant": model.variant, "iterations": model.iterations}
    for name, result in results.items():
        if name != "settings":
            print(f"{name:>10}: {result['share']:.3f} of first frames have the requested class's nearest real first frame")
    if arguments.json:
        with open(arguments.json + ".tmp", "w") as f:
            json.dump(results, f, indent=2)
        os.replace(arguments.json + ".tmp", arguments.json)


if __name__ == "__main__":
    main()
