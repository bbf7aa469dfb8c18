#!/usr/bin/env python3
"""Measures the motion controls of `posegen generate` on HumanAct12 with the posegen module.

- start pose: frame 0 of every motion against the given pose, over 100 real first poses of each
  action, and the Action2Motion classifier's accuracy on those motions against the same model's
  unconstrained samples;
- continuation: the prefix kept bit for bit, the joint speed across the seam against the real
  data's, and the classifier on the continued part against unconstrained samples;
- sequences of actions: the classifier on each segment (by position, two- and three-action
  sequences) and the speed and acceleration over each transition between segments, with the steps
  either side, against the real data's and the model's own mid-segment motion over as many frames.

Usage (from the repository root, after scripts/setup.sh):
  PYTHONPATH=build/python /usr/bin/python3 scripts/control-study.py \\
      --data ../shared/data/HumanAct12 \\
      --classifier ../shared/models/action2motion/action_recognition_model_humanact12.tar \\
      --recognizer models/recognizer/humanact12_coarse --out results/humanact12/control [--model DIR]
It writes control.json there. Each accuracy is the Action2Motion classifier's (the yardstick) and
the GCN recognizer's (posegen's own, accuracy_gcn): design choices are made on the latter.
"""
import argparse
import json
import os
import random
import re
import sys

import numpy as np
import posegen

WINDOW = 60        # the classifier's crop length, HumanAct12's
PREFIX_FRAMES = 20
SEAM_STEPS = 3     # frame steps either side of a transition that are measured with it
TRANSITION = 15    # the frames between two segments (kTransitionFrames)
SPAN = TRANSITION + 2 * SEAM_STEPS  # the frames a transition is measured over
FADE = 10          # the frames after given ones that fade in (kPrefixFadeFrames)
SECTIONS = ("unconstrained", "start_pose", "continuation", "sequences")
OWN_START = 2      # a segment's first frames after frame 0 whose acceleration is the segment's own


def step_speeds(joints):
    """(..., T, J, 3) -> (..., T-1): each frame step's largest joint displacement, metres per frame."""
    return np.linalg.norm(np.diff(joints, axis=-3), axis=-1).max(-1)


def step_accelerations(joints):
    """(..., T, J, 3) -> (..., T-2): each frame's largest joint second difference, metres per frame^2."""
    return np.linalg.norm(np.diff(joints, n=2, axis=-3), axis=-1).max(-1)


def load_clips(folder):
    clips = {}
    for name in sorted(os.listdir(folder)):
        match = re.fullmatch(r"P\d+G\d+R\d+F\d+T\d+A(\d\d)\d\d\.npy", name)
        if match:
            clips.setdefault(int(match.group(1)) - 1, []).append(np.load(os.path.join(folder, name)))
    return clips


def real_statistics(clips):
    speeds = np.concatenate([step_speeds(c) for cs in clips.values() for c in cs])
    accelerations = np.concatenate([step_accelerations(c) for cs in clips.values() for c in cs])
    # Real windows as wide as a measured transition, for a like-with-like rate of exceeding.
    width = SPAN
    windows = np.array([step_speeds(c)[s:s + width].max() for cs in clips.values() for c in cs
                        for s in range(0, len(c) - width, 5)])
    accel_windows = np.array([step_accelerations(c)[s:s + width - 1].max() for cs in clips.values() for c in cs
                              for s in range(0, len(c) - width, 5)])
    speed_p99, accel_p99 = float(np.percentile(speeds, 99)), float(np.percentile(accelerations, 99))
    return {
        "speed_p99": speed_p99,
        "acceleration_p99": accel_p99,
        "real_windows_over_speed_p99": float((windows > speed_p99).mean()),
        "real_windows_over_acceleration_p99": float((accel_windows > accel_p99).mean()),
    }


def accuracy(evaluator, motions, labels):
    """{"accuracy": the classifier's, "accuracy_gcn": the recognizer's} on motions moved to the origin."""
    result = evaluator.evaluate(np.asarray(motions, dtype=np.float32), np.asarray(labels), replications=1,
                                recenter=True)
    return {name: round(result["metrics"][name]["mean"], 4) for name in ("accuracy", "accuracy_gcn")}


def real_window(clip, start):
    """A classifier window of a real clip from `start`, padded with its last pose as training crops are."""
    window = clip[start:start + WINDOW]
    return np.concatenate([window, np.repeat(window[-1:], WINDOW - len(window), 0)])


def first_poses(clip_list, count):
    """`count` real first poses as (clip, frame): every clip's frame 0, then frames 10, 20, ... of the
    same clips, as training crops start anywhere in a clip."""
    chosen, offset = [], 0
    while len(chosen) < count:
        for clip in clip_list:
            if offset < len(clip) and len(chosen) < count:
                chosen.append((clip, offset))
        offset += 10
    return chosen, min(count, len(clip_list))


def peaks(motions, first, last):
    """Largest speed and acceleration of each motion over frames first..last."""
    window = motions[:, first:last + 1]
    return step_speeds(window).max(-1), step_accelerations(window).max(-1)


def span_peaks(motions, first):
    """Largest speed and acceleration over the SPAN frames from `first`: a transition that starts at
    frame first + SEAM_STEPS with the steps either side, or as many frames of a segment."""
    return peaks(motions, first, first + SPAN - 1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", required=True)
    parser.add_argument("--classifier", required=True)
    parser.add_argument("--recognizer", required=True, help="a GCN recognizer directory: accuracy_gcn")
    parser.add_argument("--model", default=None, help="run or package directory (default: the bundled model)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--poses-per-action", type=int, default=100)
    parser.add_argument("--samples-per-pair", type=int, default=10)
    parser.add_argument("--triples", type=int, default=600)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sections", default=",".join(SECTIONS),
                        help="comma-separated, of " + ",".join(SECTIONS) + "; the others are kept from OUT/control.json")
    args = parser.parse_args()
    sections = args.sections.split(",")
    unknown = [name for name in sections if name not in SECTIONS]
    if unknown:
        parser.error(f"--sections: unknown section '{unknown[0]}', expected some of {','.join(SECTIONS)}")
    os.makedirs(args.out, exist_ok=True)
    model = posegen.Model(args.model)
    evaluator = posegen.Evaluator(args.data, args.classifier, args.recognizer)
    clips = load_clips(args.data)
    actions = model.actions
    classes = len(actions)
    real = real_statistics(clips)
    speed_p99, accel_p99 = real["speed_p99"], real["acceleration_p99"]
    report = {"model": os.path.relpath(model.path), "variant": model.variant, "real": real}
    if set(sections) != set(SECTIONS):  # the other sections as the last full study measured them
        kept = os.path.join(args.out, "control.json")
        try:
            with open(kept) as previous:
                earlier = json.load(previous)
        except (OSError, ValueError) as error:
            sys.exit(f"{kept}: cannot keep its other sections ({error}); run every section")
        if earlier.get("model") != report["model"]:
            sys.exit(f"{kept}: measured {earlier.get('model')}, not {report['model']}; run every section")
        report.update({name: earlier[name] for name in SECTIONS if name not in sections and name in earlier})

    # Unconstrained samples: the yardstick each control is compared with.
    if "unconstrained" in sections:
        unconstrained_section(report, model, evaluator, args, classes, speed_p99, accel_p99)
    if "start_pose" in sections:
        start_pose_section(report, model, evaluator, args, clips, actions, speed_p99, accel_p99)
    if "continuation" in sections:
        continuation_section(report, model, evaluator, args, clips, speed_p99)
    if "sequences" in sections:
        sequences_section(report, model, evaluator, args, actions, speed_p99, accel_p99)
    report = {key: report[key] for key in ("model", "variant", "real") + SECTIONS if key in report}
    with open(os.path.join(args.out, "control.json.tmp"), "w") as out:
        json.dump(report, out, indent=2)
    os.replace(os.path.join(args.out, "control.json.tmp"), os.path.join(args.out, "control.json"))
    print("wrote", os.path.join(args.out, "control.json"))


def unconstrained_section(report, model, evaluator, args, classes, speed_p99, accel_p99):
    free, free_labels = [], []
    for label in range(classes):
        free.append(model.generate(label, count=args.poses_per_action, frames=WINDOW, seed=args.seed + label))
        free_labels += [label] * args.poses_per_action
    free = np.concatenate(free)
    free_accuracy = accuracy(evaluator, free, free_labels)
    own_start = step_accelerations(free[:, :OWN_START + 2])  # centred at frames 1..OWN_START
    report["unconstrained"] = {
        "accuracy": free_accuracy,
        "motions": len(free_labels),
        "start_over_acceleration_p99": float((own_start.max(-1) > accel_p99).mean()),
        # As a start pose's fade is measured: the first FADE steps and frames.
        "first_steps_over_speed_p99": float((step_speeds(free[:, :FADE + 1]).max(-1) > speed_p99).mean()),
        "first_frames_over_acceleration_p99": float((step_accelerations(free[:, :FADE + 2]).max(-1) > accel_p99).mean()),
    }
    print("unconstrained:", report["unconstrained"], flush=True)


def start_pose_section(report, model, evaluator, args, clips, actions, speed_p99, accel_p99):
    classes = len(actions)
    started, started_labels, errors, distinct, real_from_there = [], [], [], {}, []
    for label in range(classes):
        poses, distinct[actions[label]] = first_poses(clips[label], args.poses_per_action)
        for index, (clip, frame) in enumerate(poses):
            pose = clip[frame]
            real_from_there.append(real_window(clip, frame))
            motion = model.generate(label, frames=WINDOW, seed=args.seed * 100000 + label * 1000 + index,
                                    start_pose=pose)[0]
            errors.append(np.linalg.norm(motion[0] - pose.astype(np.float32), axis=-1).max())
            started.append(motion)
            started_labels.append(label)
    started = np.stack(started)
    report["start_pose"] = {
        "motions": len(started),
        "distinct_clips_per_action": distinct,
        "frame0_max_joint_error_m": float(np.max(errors)),
        "accuracy": accuracy(evaluator, started, started_labels),
        "real_windows_from_these_poses_accuracy": accuracy(evaluator, np.stack(real_from_there), started_labels),
        "start_speed_over_p99": float((step_speeds(started[:, :2])[:, 0] > speed_p99).mean()),
        # Over the fade from the given pose (its first FADE steps): any step above real p99 speed,
        # any frame above real p99 acceleration.
        "fade_speed_over_p99": float((step_speeds(started[:, :FADE + 1]).max(-1) > speed_p99).mean()),
        "fade_acceleration_over_p99": float((step_accelerations(started[:, :FADE + 2]).max(-1) > accel_p99).mean()),
    }
    print("start pose:", report["start_pose"], flush=True)


def continuation_section(report, model, evaluator, args, clips, speed_p99):
    """The first PREFIX_FRAMES of a real clip, then a whole classifier window sampled."""
    classes = len(model.actions)
    frames = PREFIX_FRAMES + WINDOW
    continued, continued_labels, exact, seams, real_after = [], [], [], [], []
    real_seams, after_seam = [], []  # the clip's own step at the seam's place; the 3 steps after the seam
    for label in range(classes):
        usable = [c for c in clips[label] if len(c) >= PREFIX_FRAMES]
        for index in range(args.poses_per_action):
            clip = usable[index % len(usable)]
            start = (index // len(usable)) * 5 % max(1, len(clip) - PREFIX_FRAMES + 1)
            prefix = clip[start:start + PREFIX_FRAMES]
            real_after.append(real_window(clip, min(start + PREFIX_FRAMES, len(clip) - 1)))
            motion = model.generate(label, frames=frames, seed=args.seed * 200000 + label * 1000 + index,
                                    prefix=prefix)[0]
            exact.append(bool(np.array_equal(motion[:PREFIX_FRAMES], prefix.astype(np.float32))))
            seams.append(step_speeds(motion[PREFIX_FRAMES - 1:PREFIX_FRAMES + 1])[0])
            after_seam.append(step_speeds(motion[PREFIX_FRAMES:PREFIX_FRAMES + 4]).max())
            if start + PREFIX_FRAMES < len(clip):
                real_seams.append(step_speeds(clip[start + PREFIX_FRAMES - 1:start + PREFIX_FRAMES + 1])[0])
            continued.append(motion[PREFIX_FRAMES:])
            continued_labels.append(label)
    # The model's own motion at the same place: frames PREFIX_FRAMES.. of unconstrained samples as long.
    own_after, own_labels = [], []
    for label in range(classes):
        own = model.generate(label, count=args.poses_per_action, frames=frames, seed=args.seed * 400000 + label)
        own_after.append(own[:, PREFIX_FRAMES:])
        own_labels += [label] * args.poses_per_action
    seams = np.array(seams)
    report["continuation"] = {
        "motions": len(continued),
        "prefix_frames": PREFIX_FRAMES,
        "prefix_bit_exact": all(exact),
        "seam_speed_p50": float(np.percentile(seams, 50)),
        "seam_speed_p99": float(np.percentile(seams, 99)),
        "seam_speed_max": float(seams.max()),
        "seams_over_real_p99": float((seams > speed_p99).mean()),
        # Like for like: the real clips' own step at that place, where they go on past the prefix.
        "real_clips_at_the_seam_over_real_p99": float((np.array(real_seams) > speed_p99).mean()),
        "real_clips_at_the_seam": len(real_seams),
        "steps_after_seam_over_real_p99": float((np.array(after_seam) > speed_p99).mean()),
        "continued_accuracy": accuracy(evaluator, np.stack(continued), continued_labels),
        "real_windows_after_these_prefixes_accuracy": accuracy(evaluator, np.stack(real_after), continued_labels),
        "unconstrained_frames_after_20_accuracy": accuracy(evaluator, np.concatenate(own_after), own_labels),
    }
    print("continuation:", report["continuation"], flush=True)


def sequences_section(report, model, evaluator, args, actions, speed_p99, accel_p99):
    """Every ordered pair, and random triples, WINDOW frames a segment."""
    classes = len(actions)
    rng = random.Random(args.seed)
    pairs = [(a, b) for a in range(classes) for b in range(classes) if a != b]
    triples = []
    while len(triples) < args.triples:
        t = (rng.randrange(classes), rng.randrange(classes), rng.randrange(classes))
        if t[0] != t[1] and t[1] != t[2]:
            triples.append(t)
    sequences = {}
    stride = WINDOW + TRANSITION  # a segment and the transition after it
    for name, plans, per_plan in (("two", pairs, args.samples_per_pair), ("three", triples, 1)):
        speed_peaks, accel_peaks, mid_speed_peaks, mid_accel_peaks = [], [], [], []
        seam_accels, start_accels = [], []  # at a segment's frame 0, and at its frames 1..OWN_START
        blend_speeds, own_speeds = [], []  # the transition's own steps; the segments' steps either side
        windows, window_labels = [[] for _ in plans[0]], [[] for _ in plans[0]]
        for index, plan in enumerate(plans):
            segments = [(actions[label], WINDOW) for label in plan]
            motions = model.generate(actions=segments, count=per_plan, seed=args.seed * 300000 + index)
            for position, label in enumerate(plan):
                start = position * stride
                windows[position].append(motions[:, start:start + WINDOW])
                window_labels[position] += [label] * per_plan
                if position > 0:  # the transition before this segment, with the steps either side
                    s, a = span_peaks(motions, start - TRANSITION - SEAM_STEPS)
                    speed_peaks.append(s)
                    accel_peaks.append(a)
                    seam_accels.append(step_accelerations(motions[:, start - 1:start + 2])[:, 0])
                    start_accels.append(step_accelerations(motions[:, start:start + OWN_START + 2]).max(-1))
                    before = start - TRANSITION - 1  # the previous segment's last frame
                    blend_speeds.append(step_speeds(motions[:, before:start + 1]).max(-1))
                    own_speeds.append(np.maximum(step_speeds(motions[:, before - SEAM_STEPS:before + 1]).max(-1),
                                                 step_speeds(motions[:, start:start + SEAM_STEPS + 1]).max(-1)))
                # As many frames in the middle of the segment: the model's ordinary motion.
                s, a = span_peaks(motions, start + (WINDOW - SPAN) // 2)
                mid_speed_peaks.append(s)
                mid_accel_peaks.append(a)
        hits = [accuracy(evaluator, np.concatenate(windows[position]), window_labels[position])
                for position in range(len(plans[0]))]
        speed_peaks, accel_peaks = np.concatenate(speed_peaks), np.concatenate(accel_peaks)
        mid_speed_peaks, mid_accel_peaks = np.concatenate(mid_speed_peaks), np.concatenate(mid_accel_peaks)
        sequences[name] = {
            "sequences": len(plans) * per_plan,
            "segment_frames": WINDOW,
            "transition_frames": TRANSITION,
            "accuracy_by_position": hits,
            "transitions": int(speed_peaks.size),
            "measured_frames": SPAN,
            "transition_speed_max": float(speed_peaks.max()),
            "transition_acceleration_max": float(accel_peaks.max()),
            "transitions_over_speed_p99": float((speed_peaks > speed_p99).mean()),
            "transitions_over_acceleration_p99": float((accel_peaks > accel_p99).mean()),
            # Where a transition's accelerations above p99 are: at the step from the transition into
            # the segment, or at the segment's own first frames (as unconstrained samples' start).
            "seam_over_acceleration_p99": float((np.concatenate(seam_accels) > accel_p99).mean()),
            "segment_start_over_acceleration_p99": float((np.concatenate(start_accels) > accel_p99).mean()),
            # Where a transition's speeds above p99 are: in its own steps (from the previous segment's
            # last frame to the next one's first), or in the segments' own steps either side.
            "blend_over_speed_p99": float((np.concatenate(blend_speeds) > speed_p99).mean()),
            "segments_either_side_over_speed_p99": float((np.concatenate(own_speeds) > speed_p99).mean()),
            "mid_segment_speed_max": float(mid_speed_peaks.max()),
            "mid_segment_acceleration_max": float(mid_accel_peaks.max()),
            "mid_segment_over_speed_p99": float((mid_speed_peaks > speed_p99).mean()),
            "mid_segment_over_acceleration_p99": float((mid_accel_peaks > accel_p99).mean()),
        }
        print(f"{name}-action sequences:", sequences[name], flush=True)
    report["sequences"] = sequences


if __name__ == "__main__":
    sys.exit(main())
