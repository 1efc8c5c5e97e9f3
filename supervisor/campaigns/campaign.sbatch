#!/bin/bash
# One shard of a campaign per task of a Slurm job array:
#   sbatch --array=1-N campaign.sbatch CAMPAIGN OUT N
# CAMPAIGN: a campaign file or a built-in name; OUT: a directory every node sees (task I writes OUT/I);
# N: the shard count, the array's size (a task re-run alone, --array=3, still needs it).
#SBATCH --job-name=eha-campaign
#SBATCH --cpus-per-task=1
#SBATCH --requeue
set -euo pipefail
campaign=$1 out=$2 n=$3
# --resume: a requeued task continues its own shard directory instead of refusing it.
exec eha campaign run "$campaign" \
    --shard "${SLURM_ARRAY_TASK_ID}/${n}" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --resume --out "${out}/${SLURM_ARRAY_TASK_ID}"
