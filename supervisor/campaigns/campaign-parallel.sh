#!/bin/bash
# A campaign in N shards on one machine with GNU parallel, then the merge:
#   campaign-parallel.sh CAMPAIGN OUT N
# Shard I goes to OUT/I (--resume: run the script again after an interruption and it continues), the
# merged result to OUT/merged. GNU parallel runs as many shards at a time as the machine has CPUs, each
# on one worker (--jobs 1).
set -euo pipefail
campaign=$1 out=$2 n=$3
parallel --halt now,fail=1 \
    eha campaign run "$campaign" --shard {}/"$n" --jobs 1 --resume --out "$out"/{} \
    ::: $(seq 1 "$n")
eha campaign merge $(seq -f "$out/%g" 1 "$n") --out "$out/merged"
