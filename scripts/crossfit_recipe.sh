#!/usr/bin/env bash
# One cross-fitting fold baseline trained with the shipped baseline's full recipe (issue 13, item 2), resumable.
#   scripts/crossfit_recipe.sh FOLD [THREADS]      (env: K folds, default 3; RUNS, default runs/crossfit3)
# The recipe is the shipped baseline's (README "Baseline forecaster and physics reference", steps 1, 2, 3 and 5),
# stage for stage, on the k - 1 folds that are not FOLD (model/configs/baseline.json otherwise: batch 32,
# warm-up 300, cosine to 1 %):
#   stage 1: 16 epochs, lr 1e-3, winner by joint ADE alone (final_weight=0)
#   stage 2: 40 epochs from stage 1's last epoch, lr 6e-4, winner by joint ADE + FDE (final_weight=1); the weights
#            of its epoch ends 33-40 averaged (`srefiner average-baseline`) into RUNS/s2/fold_FOLD/avg.pt
#   stage 3: 10 epochs from that average, lr 1.5e-4, warm-up 500, end-point regression weight 1; the weights of
#            its epoch ends 7-10 averaged into RUNS/fold_FOLD.pt, the fold baseline.
# Each stage is one `srefiner crossfit --fold FOLD` run: it validates on a seeded 1,000 of the held-out scenes after
# every epoch, and after its last epoch predicts the whole held-out fold (RUNS/sN/fold_FOLD/oof.json, modes in
# RUNS/sN/pred; the fold that finishes a stage last also writes RUNS/sN/crossfit.json, with the shipped baseline's
# validation figures). Run it again after an interruption: finished stages are skipped (their oof.json exists),
# an unfinished one resumes exactly from its last.pt. Folds run in parallel processes, one core each.
# When every fold is done: `srefiner crossfit --folds K --from-checkpoints RUNS --pred-dir DIR` writes the
# out-of-fold modes of every training scene (RUNS/folds.json is stage 1's split, the same in every stage).
set -euo pipefail
cd "$(dirname "$0")/.."
FOLD=${1:?usage: scripts/crossfit_recipe.sh FOLD [THREADS]}
THREADS=${2:-1}
K=${K:-3}
RUNS=${RUNS:-runs/crossfit3}
SREFINER=${SREFINER:-.venv/bin/srefiner}
# EXTRA: more options for every stage, e.g. EXTRA="--max-train-scenes 64 --max-val-scenes 16" for a smoke run
read -r -a extra <<<"${EXTRA:-}"
common=(--folds "$K" --fold "$FOLD" --num-threads "$THREADS" --max-val-scenes 1000 --resume "${extra[@]}")

stage() {  # stage N INIT(or -) EPOCHS LR [--set ...]
    local n=$1 init=$2 epochs=$3 lr=$4
    shift 4
    [[ -f $RUNS/s$n/fold_$FOLD/oof.json ]] && return 0  # done (the fold that finished last wrote sN/crossfit.json)
    local from=()
    [[ $init != - ]] && from=(--init-from "$init")
    "$SREFINER" crossfit "${common[@]}" "${from[@]}" --epochs "$epochs" --lr "$lr" "$@" \
        --out "$RUNS/s$n" --pred-dir "$RUNS/s$n/pred"
}

average() {  # average RUN_DIR FIRST LAST OUT: the weights of RUN_DIR's epoch ends FIRST..LAST
    local d=$1 first=$2 last=$3 out=$4 e files=()
    [[ -f $out ]] && return 0
    for ((e = first; e <= last; e++)); do files+=("$d/epoch_$e.pt"); done
    "$SREFINER" average-baseline "${files[@]}" --meta-from "$d/last.pt" --out "$out" --threads "$THREADS"
}

stage 1 - 16 0.001 --set final_weight=0
stage 2 "$RUNS/s1/fold_$FOLD/last.pt" 40 0.0006 --set final_weight=1 --set keep_epochs=8
average "$RUNS/s2/fold_$FOLD" 33 40 "$RUNS/s2/fold_$FOLD/avg.pt"
stage 3 "$RUNS/s2/fold_$FOLD/avg.pt" 10 0.00015 --set final_weight=1 --set warmup_steps=500 \
    --set final_reg_weight=1 --set keep_epochs=4
average "$RUNS/s3/fold_$FOLD" 7 10 "$RUNS/fold_$FOLD.pt"
cp "$RUNS/s1/folds.json" "$RUNS/folds.json"
