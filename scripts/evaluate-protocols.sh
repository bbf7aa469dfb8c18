#!/usr/bin/env bash
# Evaluates the real-vs-real row and each given model under every evaluation protocol, with
# the published Action2Motion classifier (randn h0) and the GCN recognizer's fid_gcn:
#
#   scripts/evaluate-protocols.sh OUT_DIR [ROW=MODEL_DIR[@GUIDANCE] ...]
#     writes OUT_DIR/PROTOCOL/real.json and OUT_DIR/PROTOCOL/ROW.json; MODEL_DIR@S samples the model
#     with classifier-free guidance `--guidance S`, MODEL_DIR alone at the model's own default scale
#
# PROTOCOLS (default "matched actor a2m-uniform"), SAMPLES (3000; actor scores every clip once
# instead), REPLICATIONS (20), THREADS (0: all cores), RECOGNIZER (empty: no fid_gcn).
# A file already made with the same protocol, sample count, replications and fid_gcn choice, of
# the same weights, is kept (REEVALUATE=1 redoes it). Same weights: the file's source model is
# another folder whose checkpoint.pt is byte-identical to this one (a copy, or a packaging of the
# same run), or it is this folder and the file is newer than its checkpoint.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?output folder}
shift
shared="${POSEGEN_SHARED:-../shared}"
bin="${POSEGEN_BIN:-./build/posegen}"
samples=${SAMPLES:-3000}
replications=${REPLICATIONS:-20}
recognizer=${RECOGNIZER-models/recognizer/humanact12_coarse_all_subjects}
common=(--data "$shared/data/HumanAct12"
        --classifier "$shared/models/action2motion/action_recognition_model_humanact12.tar"
        --samples "$samples" --replications "$replications")
[ -z "$recognizer" ] || common+=(--recognizer "$recognizer")
same_weights() {  # EVALUATION.json MODEL_DIR
  local evaluated
  evaluated=$(python3 -c 'import json,sys; s=json.load(open(sys.argv[1]))["source"]; print(s[6:] if s.startswith("model ") else "")' "$1")
  [ -n "$evaluated" ] || return 1
  if [ "$(realpath -m "$evaluated")" = "$(realpath -m "$2")" ]; then [ "$1" -nt "$2/checkpoint.pt" ]
  else cmp -s "$evaluated/checkpoint.pt" "$2/checkpoint.pt"; fi
}
rows=("real=")
for row in "$@"; do
  [[ $row == *=* ]] || { echo "scripts/evaluate-protocols.sh: '$row' is not ROW=MODEL_DIR" >&2; exit 1; }
  model=${row#*=} model=${model%@*}
  [ -f "$model/checkpoint.pt" ] || { echo "$model/checkpoint.pt: missing" >&2; exit 1; }
  rows+=("$row")
done
for protocol in ${PROTOCOLS:-matched actor a2m-uniform}; do
  mkdir -p "$out/$protocol"
  for row in "${rows[@]}"; do
    name=${row%%=*} model=${row#*=} json="$out/$protocol/${row%%=*}.json" guidance=
    if [[ $model == *@* ]]; then guidance=${model##*@} model=${model%@*}; fi
    # Without @S a model samples at its own default scale (posegen package --guidance), else 1.
    wanted=(--guidance "${guidance:-1}"); [ -n "$guidance" ] || [ -z "$model" ] || wanted=(--guidance-of-model "$model")
    if [ -z "${REEVALUATE:-}" ] && [ -f "$json" ] && { [ -z "$model" ] || same_weights "$json" "$model"; } &&
       python3 scripts/evaluation-matches.py "$json" --protocol "$protocol" --samples "$samples" \
         --replications "$replications" --fid-gcn "$([ -n "$recognizer" ] && echo yes || echo no)" \
         "${wanted[@]}" 2>/dev/null; then
      echo "$json: kept (same protocol)"
      continue
    fi
    source=(--real); [ -z "$model" ] || source=(--model "$model")
    [ -z "$guidance" ] || source+=(--guidance "$guidance")
    echo "posegen evaluate ${source[*]} --protocol $protocol ${common[*]} --json $json"
    "$bin" --threads "${THREADS:-0}" evaluate "${source[@]}" --protocol "$protocol" "${common[@]}" --json "$json" |
      grep -E '^(source|protocol|scored|  fid|  accuracy|  diversity|  multimodality|  first_frame|evaluated)'
  done
done
