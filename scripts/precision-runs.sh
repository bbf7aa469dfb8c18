#!/bin/bash
# 2000 iterations of a2m and proposed in fp32 and bf16, two at a time, one thread each.
cd /work/main
B=build/posegen
D=../shared/data/HumanAct12
for preset in a2m proposed; do
  for p in fp32 bf16; do
    $B --threads 1 train --preset $preset --data $D --out runs/precision/$preset-$p --iters 2000 --precision $p --checkpoint-every 500 --log-every 50 $( [ -f runs/precision/$preset-$p/checkpoint.pt ] && echo --resume ) > runs/precision/$preset-$p.log 2>&1 &
  done
  wait
done
echo done > runs/precision/DONE
