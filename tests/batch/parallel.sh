#!/usr/bin/env bash
# GNU parallel, end to end: each campaign (the catalogue, a 200-entry Monte Carlo) unsharded, then in four
# shards by supervisor/campaigns/campaign-parallel.sh (the recipe of supervisor/campaigns/README.md) and
# merged; the merge must equal the unsharded run. Usage: parallel.sh WORK (an empty or new directory).
set -euo pipefail
REPO=$(cd "$(dirname "$0")/../.." && pwd)
. "$REPO/tests/batch/lib.sh"
[ $# = 1 ] || fail "usage: parallel.sh WORK"
work=$1
mkdir -p "$work"
work=$(cd "$work" && pwd)
need parallel
parallel --version 2>/dev/null | grep -q 'GNU parallel' ||
    fail "parallel is not GNU parallel (moreutils ships another program of that name)"
use_eha
trap 'stop_group "$bg_pid"' EXIT
trap 'exit 130' INT TERM
write_mc200 "$work"
for c in $CAMPAIGNS; do
    run_whole "$c" "$work"
    t0=$(now)
    in_bg "$REPO/supervisor/campaigns/campaign-parallel.sh" "$(campaign_arg "$c" "$work")" "$work/parallel-$c" 4 \
        >"$work/parallel-$c.log" 2>&1 || { cat "$work/parallel-$c.log" >&2; fail "$c: campaign-parallel.sh failed"; }
    echo "timing: $c in 4 shards under GNU parallel, merge included: $(since "$t0") s"
    same_results "$work/whole-$c" "$work/parallel-$c/merged"
done
echo "parallel.sh: ok"
