# Shared by slurm.sh and parallel.sh (sourced): the campaigns they run, the unsharded reference run, the
# comparison of a merged result with it, and the wall-clock figures they print.

# The campaigns: the built-in catalogue (42 entries) and the built-in Monte Carlo at 200 draws.
CAMPAIGNS="catalogue mc200"

# eha on PATH: $EHA_BIN (the release binary the test gives) or the repository's target/release.
use_eha() {
    local bin=${EHA_BIN:-$REPO/target/release/eha}
    [ -x "$bin" ] || fail "no eha binary at $bin: build it first (cargo build --release --workspace)"
    PATH="$(dirname "$bin"):$PATH"
    export PATH
}

fail() {
    echo "$(basename "$0"): $*" >&2
    exit 1
}

need() {
    local c
    for c in "$@"; do
        command -v "$c" >/dev/null || fail "$c not found: install the packages .ci/run installs"
    done
}

now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# Writes $1/mc200.toml (and the base it names): the built-in montecarlo with 200 draws.
write_mc200() {
    sed -e 's/^draws = .*/draws = 200/' -e 's/^name = .*/name = "montecarlo-200"/' \
        "$REPO/supervisor/campaigns/montecarlo.toml" >"$1/mc200.toml"
    grep -q '^draws = 200$' "$1/mc200.toml" || fail "montecarlo.toml has no 'draws = ' line to set"
    cp "$REPO/supervisor/campaigns/base-short.toml" "$1/"
}

# The argument `eha campaign run` takes for campaign $1 in work directory $2.
campaign_arg() {
    case $1 in
    mc200) echo "$2/mc200.toml" ;;
    *) echo "$1" ;;
    esac
}

# Runs campaign $1 unsharded into $2/whole-$1 (two workers) and prints its wall time.
run_whole() {
    local t0
    t0=$(now)
    in_bg eha campaign run "$(campaign_arg "$1" "$2")" --jobs 2 --out "$2/whole-$1" >"$2/whole-$1.log" 2>&1 ||
        { cat "$2/whole-$1.log" >&2; fail "$1: the unsharded run failed"; }
    echo "timing: $1 unsharded (--jobs 2): $(since "$t0") s"
}

# results.csv of $1 equals $2's, the last column (wall_s, the one wall-clock field) aside: every entry,
# outcome, latency and trace hash; and both are the same campaign.
same_results() {
    local a=$1/results.csv b=$2/results.csv
    [ -s "$a" ] && [ -s "$b" ] || fail "no results.csv in $1 or $2"
    head -1 "$a" | grep -q ',wall_s$' || fail "$a: wall_s is not the last column"
    if ! diff <(sed 's/,[^,]*$//' "$a") <(sed 's/,[^,]*$//' "$b") >"$2.diff"; then
        head -20 "$2.diff" >&2
        fail "$2 differs from $1 (diff in $2.diff)"
    fi
    local rows
    rows=$(($(wc -l <"$a") - 1))
    echo "equal: $2 and $1, $rows rows (wall_s aside)"
}

# Ends process $1 (if given and alive): SIGTERM, up to $2 s (default 10), then SIGKILL.
stop_pid() {
    local p=$1 i
    [ -n "$p" ] || return 0
    kill -TERM "$p" 2>/dev/null || return 0
    for i in $(seq $((${2:-10} * 10))); do
        kill -0 "$p" 2>/dev/null || return 0
        sleep 0.1
    done
    kill -KILL "$p" 2>/dev/null || true
}

# Ends process group $1 (if given): SIGTERM to every member, up to 10 s, then SIGKILL.
stop_group() {
    local g=$1 i
    [ -n "$g" ] || return 0
    kill -TERM -- "-$g" 2>/dev/null || return 0
    for i in $(seq 100); do
        kill -0 -- "-$g" 2>/dev/null || return 0
        sleep 0.1
    done
    kill -KILL -- "-$g" 2>/dev/null || true
}

# Runs "$@" in a process group of its own, in the background, and waits for it: a SIGTERM to this script
# is then handled at once (bash runs a trap only after its foreground command ends), and the trap can end
# the whole group ($bg_pid) with stop_group.
bg_pid=
in_bg() {
    setsid "$@" &
    bg_pid=$!
    local rc=0
    wait "$bg_pid" || rc=$?
    bg_pid=
    return "$rc"
}
