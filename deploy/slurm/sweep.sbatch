#!/usr/bin/env bash
# One shard of a garcia-twin sweep per task of a Slurm job array.
#
#   sbatch --array=0-7 deploy/slurm/sweep.sbatch sweeps/robustness.toml out/sweeps/robustness
#   garcia-twin sweep merge out/sweeps/robustness        # once every task has finished
#
# The array is the whole sweep: task i runs shard i of N = the number of tasks
# (`--shard auto` reads SLURM_ARRAY_TASK_ID, _MIN, _STEP and _COUNT, so
# --array=1-8 works too). Extra arguments go to `garcia-twin sweep`; to rerun
# only some shards, pass their ids and the number of shards:
#
#   sbatch --array=3,7 deploy/slurm/sweep.sbatch SWEEP.toml DIR --shards 8
#
# --cpus-per-task becomes --threads. The output directory must be on a file
# system every node sees. A task stopped by its time limit or by preemption
# (SIGTERM) keeps its finished rows; `--resume` below makes a requeued task
# run only what is missing.
#
# The binary: $GARCIA_TWIN if set, else `garcia-twin` on PATH (`cargo install
# --path .`), else target/release/garcia-twin under the directory sbatch was
# run from ($SLURM_SUBMIT_DIR: submit from the checkout after `cargo build
# --release`). Without one the task fails at once, saying so, instead of every
# task failing with `garcia-twin: not found`.
#SBATCH --job-name=garcia-sweep
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
#SBATCH --requeue
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: sbatch --array=0-N deploy/slurm/sweep.sbatch SWEEP.toml OUT_DIR [garcia-twin sweep flags]" >&2
    exit 2
fi
sweep=$1
out=$2
shift 2
# Builtins only (no dirname, no which).
fail() {
    echo "sweep.sbatch: $*" >&2
    exit 127
}
if [ -n "${GARCIA_TWIN:-}" ]; then
    # A path, or a command name looked up on PATH.
    bin=$(command -v "$GARCIA_TWIN") && [ -f "$bin" ] && [ -x "$bin" ] \
        || fail "GARCIA_TWIN=$GARCIA_TWIN is not an executable file (nor a command on PATH)"
elif bin=$(command -v garcia-twin); then
    :
else
    submit=${SLURM_SUBMIT_DIR:-$PWD}
    bin=$submit/target/release/garcia-twin
    [ -f "$bin" ] && [ -x "$bin" ] || fail "garcia-twin is neither on PATH nor at $bin: \
install it with \`cargo install --path .\` or build it with \`cargo build --release\` in the checkout \
you submit from (or set GARCIA_TWIN to the binary)"
fi
exec "$bin" sweep "$sweep" --out "$out" --shard auto \
    --threads "${SLURM_CPUS_PER_TASK:-1}" --resume "$@"
