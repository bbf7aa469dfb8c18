#!/usr/bin/env python3
"""Says whether a `posegen evaluate --json` file was made with the given protocol.

    evaluation-matches.py FILE --samples N --replications R [--h0 randn|zero]
                          [--protocol matched|a2m-uniform|actor] [--fid-gcn yes|no] [--iteration N]
                          [--guidance S | --guidance-of-model MODEL_DIR]

--guidance-of-model wants the scale MODEL_DIR samples with by default (its config.json's
sampling.guidance, `posegen package --guidance`; else 1). A file from before protocols were
recorded is an a2m-uniform evaluation, and one from before guidance was recorded sampled without
it (1). Under actor the scored
count is the data set's clip count, so --samples is not compared there.

Exit 0 when every given setting matches; otherwise exit 1 with one line naming the file and the
first difference. Shared by evaluate-protocols.sh (which evaluations to keep) and
ship-model.sh (which evaluation may ship as metrics.json), so both judge alike.
"""
import argparse
import json
import sys

parser = argparse.ArgumentParser()
parser.add_argument("file")
parser.add_argument("--samples", type=int, required=True)
parser.add_argument("--replications", type=int, required=True)
parser.add_argument("--h0", default="randn")
parser.add_argument("--protocol", default="matched", choices=["matched", "a2m-uniform", "actor"])
parser.add_argument("--fid-gcn", choices=["yes", "no"])
parser.add_argument("--iteration", type=int)
given = parser.add_mutually_exclusive_group()
given.add_argument("--guidance", type=float, default=1.0)
given.add_argument("--guidance-of-model")
args = parser.parse_args()
if args.guidance_of_model is not None:
    try:
        packaged = json.load(open(f"{args.guidance_of_model}/config.json"))["config"]
    except (OSError, ValueError, KeyError) as error:
        sys.exit(f"{args.guidance_of_model}/config.json: not a posegen model config ({error})")
    args.guidance = packaged.get("sampling", {}).get("guidance", 1.0)

try:
    evaluation = json.load(open(args.file))
    settings, metrics = evaluation["settings"], evaluation["metrics"]
except (OSError, ValueError, KeyError) as error:
    sys.exit(f"{args.file}: not a posegen evaluation ({error})")
settings.setdefault("protocol", "a2m-uniform")
if "model_variant" in settings:  # a model's samples; given or real motions have no guidance
    settings.setdefault("guidance", 1.0)
    if settings["guidance"] != args.guidance:
        sys.exit(f"{args.file}: guidance is {settings['guidance']}, wanted {args.guidance}")
wanted = {"protocol": args.protocol, "replications": args.replications, "h0": args.h0}
if args.protocol != "actor":
    wanted["samples"] = args.samples
if args.iteration is not None:
    wanted["model_iteration"] = args.iteration
for name, value in wanted.items():
    if settings.get(name) != value:
        sys.exit(f"{args.file}: {name} is {settings.get(name)}, wanted {value}")
if args.fid_gcn is not None and ("fid_gcn" in metrics) != (args.fid_gcn == "yes"):
    sys.exit(f"{args.file}: fid_gcn is {'present' if 'fid_gcn' in metrics else 'absent'}, wanted {'present' if args.fid_gcn == 'yes' else 'absent'}")
