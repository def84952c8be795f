#!/usr/bin/env bash
# Issue 32's figure: steps/s through Python of legible's two-block env (one env, gymnasium.make,
# the vector env of 16 on 1 and 2 threads, the raw native type) against robosuite's Lift, on one
# machine in one session, plus the Rust step from criterion for the binding's overhead.
#
#   crates/legible-py/bench/run.sh [options]
#
# Options (each also as an environment variable, the option wins):
#   --steps N        robosuite's timed steps per repeat, and the legible vector env's step calls
#                    (of 16 env steps each) (STEPS, 2000)
#   --legible-steps N  timed steps per repeat of legible's single-env cases (LEGIBLE_STEPS, 20000:
#                    about 50 episodes; a step costs ~9 us without physics and ~50 us with, so a
#                    few episodes give a noisy figure; 20000 steps take ~0.5 s)
#   --warmup N       untimed steps first (WARMUP, 200)
#   --resets N       timed resets per repeat (RESETS, 50)
#   --repeats N      timed repeats; medians are reported (REPEATS, 5)
#   --skip-criterion do not run the Rust bench (SKIP_CRITERION=1)
#   --skip-install   reuse the wheel already in the legible venv (SKIP_INSTALL=1)
#   --date D         the records' date tag (DATE, today in UTC)
#   --out-dir DIR    where the records go (OUT_DIR, <repo>/docs/perf)
# CRITERION_ARGS: extra arguments for criterion (e.g. "--warm-up-time 1 --measurement-time 2").
#
# Venvs: ${CARGO_TARGET_DIR:-<repo>/target}/bench-venv-legible (numpy, gymnasium, the wheel built
# from this checkout); robosuite's is $ROBOSUITE_VENV, else /work/robosuite_venv, else it is made
# as ${CARGO_TARGET_DIR:-<repo>/target}/bench-venv-robosuite from requirements-robosuite.txt.
#
# Writes <out-dir>/python_<date>_{lscpu.txt,criterion.json,legible_run1.json,robosuite_run1.json,
# legible_run2.json,robosuite_run2.json} (the two tools alternate: legible, robosuite, legible,
# robosuite), then prints report.py's table and writes it to <out-dir>/python_<date>_report.md (the
# file docs/PERFORMANCE.md includes; CI checks it against the records).
set -euo pipefail

bench_dir="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$bench_dir/../../.." && pwd)"
target="${CARGO_TARGET_DIR:-$repo/target}"

steps="${STEPS:-2000}"
legible_steps="${LEGIBLE_STEPS:-20000}"
warmup="${WARMUP:-200}"
resets="${RESETS:-50}"
repeats="${REPEATS:-5}"
skip_criterion="${SKIP_CRITERION:-0}"
skip_install="${SKIP_INSTALL:-0}"
date_tag="${DATE:-$(date -u +%F)}"
out_dir="${OUT_DIR:-$repo/docs/perf}"

while [ "$#" -gt 0 ]; do
  case "$1" in
    --steps) steps="$2"; shift 2 ;;
    --legible-steps) legible_steps="$2"; shift 2 ;;
    --warmup) warmup="$2"; shift 2 ;;
    --resets) resets="$2"; shift 2 ;;
    --repeats) repeats="$2"; shift 2 ;;
    --skip-criterion) skip_criterion=1; shift ;;
    --skip-install) skip_install=1; shift ;;
    --date) date_tag="$2"; shift 2 ;;
    --out-dir) out_dir="$2"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
    *) echo "run.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
mkdir -p "$out_dir"
prefix="$out_dir/python_$date_tag"
export PYTHONDONTWRITEBYTECODE=1
pip_q=(--quiet --disable-pip-version-check)

# The legible venv: made once, the wheel (re)built from this checkout unless --skip-install.
leg_venv="$target/bench-venv-legible"
if [ ! -x "$leg_venv/bin/python" ]; then
  echo "== making $leg_venv"
  python3 -m venv "$leg_venv"
  "$leg_venv/bin/pip" install "${pip_q[@]}" -r "$bench_dir/requirements.txt"
fi
if [ "$skip_install" != 1 ]; then
  echo "== pip install $repo/crates/legible-py into $leg_venv (maturin, cargo target $target)"
  CARGO_TARGET_DIR="$target" "$leg_venv/bin/pip" install "${pip_q[@]}" --force-reinstall --no-deps \
    "$repo/crates/legible-py"
fi
if ! "$leg_venv/bin/python" -c "import legible" 2>/dev/null; then
  echo "run.sh: $leg_venv has no working legible wheel (run without --skip-install)" >&2
  exit 1
fi

# The robosuite venv.
if [ -n "${ROBOSUITE_VENV:-}" ]; then
  rs_venv="$ROBOSUITE_VENV"
elif [ -x /work/robosuite_venv/bin/python ]; then
  rs_venv=/work/robosuite_venv
else
  rs_venv="$target/bench-venv-robosuite"
  if [ ! -x "$rs_venv/bin/python" ]; then
    echo "== making $rs_venv"
    python3 -m venv "$rs_venv"
    "$rs_venv/bin/pip" install "${pip_q[@]}" -r "$bench_dir/requirements-robosuite.txt"
  fi
fi
echo "== robosuite venv: $rs_venv"

{
  lscpu
  echo
  echo "uptime at the start: $(uptime)"
  echo "nproc: $(nproc)"
} > "${prefix}_lscpu.txt"
echo "== $(uptime)"

if [ "$skip_criterion" != 1 ]; then
  # one step, and the batch of 16: sequential, on the lockstep pool of 2, on the old rayon split
  crit_filter='^env_step$|^env_batch_step_16(_pool2|_rayon2)?$'
  crit_cmd="RAYON_NUM_THREADS=1 cargo bench --locked -p glmm-sim --bench sim -- '$crit_filter' ${CRITERION_ARGS:-}"
  echo "== $crit_cmd"
  started="$(date +%s)"
  # shellcheck disable=SC2086 # CRITERION_ARGS is a list of words
  (cd "$repo" && RAYON_NUM_THREADS=1 CARGO_TARGET_DIR="$target" cargo bench --locked -p glmm-sim \
    --bench sim -- "$crit_filter" ${CRITERION_ARGS:-})
  "$leg_venv/bin/python" "$bench_dir/criterion_json.py" --criterion "$target/criterion" \
    --started "$started" --command "$crit_cmd" --out "${prefix}_criterion.json"
else
  echo "== criterion skipped (--skip-criterion): report.py uses ${prefix}_criterion.json if an" \
    "earlier run left one (it prints that record's date), else the overhead rows stay empty"
fi

common=(--warmup "$warmup" --resets "$resets" --repeats "$repeats")
for run in 1 2; do
  echo "== run $run: legible ($legible_steps steps, vector $steps calls; x $repeats)"
  (cd "$bench_dir" && "$leg_venv/bin/python" bench_steps.py --steps "$legible_steps" \
    --vector-calls "$steps" "${common[@]}" --out "${prefix}_legible_run$run.json")
  echo "== run $run: robosuite ($steps steps x $repeats)"
  (cd "$bench_dir" && "$rs_venv/bin/python" bench_robosuite.py --steps "$steps" "${common[@]}" \
    --out "${prefix}_robosuite_run$run.json")
done

echo
# From the repository with a relative prefix, so that the report names its records as the docs do.
(cd "$repo" && python3 "$bench_dir/report.py" --write "${prefix#"$repo"/}")   # prints the table, writes ${prefix}_report.md
