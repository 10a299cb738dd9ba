#!/usr/bin/env bash
# Go / no-go of the scene-aware refiner (issue 13, step 4): one protocol for every row, only the network and
# the training inputs change. 20,000 seeded training scenes (--max-train-scenes, seed 0), 3 epochs, the rest of
# model/configs/refiner.json (lr 3e-4, warm-up 500, cosine, dropout 0.1, Huber beta 0.5, end-point weight 1,
# history hidden for 20 % of the agents), best epoch on 1,000 validation scenes; then every validation scene is
# scored by `srefiner refiner-report`.
#   a: today's network (no context, one shared T-T/T-L stack, 4 heads) on in-sample modes
#   b: scene-aware network on in-sample modes       c: today's network on out-of-fold modes
#   d: scene-aware network on out-of-fold modes (`srefiner crossfit` first)
#   e: scene-aware network that also reads the shipped baseline's per-mode embeddings (the `Predict` variant),
#      on its in-sample modes (`srefiner predict-cache --embeddings --pred-dir .cache/predictions/baseline_emb`)
#   f: scene-aware network whose (agent, mode) tokens also attend to the agent's other modes (mode_attention),
#      on in-sample modes (compare with b)
#   g: (b) with the loss on the scored agents only (regress=scored; the metric scores only those)
#   h: (b) with more capacity: width 128 and 2 T-T/T-L layers per iteration (issue 13, step 3)
# Rows a-h use the network of their time (topology updated every iteration, 8 lanes per trajectory, the paper's
# T-T keys, 3 iterations), pinned below because model/configs/refiner.json has since changed. Later rows use the
# shipped network of model/configs/refiner.json as it is (0.3.0: topology computed once, 4 lanes, edge-bias T-T
# attention, 2 iterations):
#   b2: (b) on the shipped network (the reference of the rows below)
#   i: (b2) with Huber beta 0.1 instead of 0.5 (close to L1)
#   j: (b2) with the official code's loss, Laplace NLL with a learned per-step scale (loss=laplace)
#   k: (b2) with the Euclidean distance per step as the loss (loss=distance: the metric's own error)
#   l: (j) plus the Huber(0.5) loss at weight 1 (huber_mix=1: the tails that the miss rates count)
#   m: (k) with the end point weighted 10x (final_weight=10: the winner is chosen by ADE + 10 FDE, close to the
#      metric's FDE-only choice, and the winner's last step counts 10x more in the loss)
#   n: (j) at lr 1e-3 instead of 3e-4 (is the 3-epoch budget limited by the step size?)
#   o: (j) with the training modes perturbed (augment_prob=0.5: speed x N(1, 0.08), heading + N(0, 0.05) rad per
#      (agent, mode), half the scenes), so that it learns larger corrections than in-sample modes need
#   p: (j) with attention over each agent's own K modes (mode_attention, as row f did for the Huber loss)
#   q: (j) without dropout (dropout=0: the training loss still falls at epoch 8 of the shipped run)
#   r: (e) on the shipped network with the Laplace loss: the `Predict` variant that also reads the shipped baseline's
#      per-mode embeddings, on its in-sample modes (compare with j)
#   s: (j) with the Laplace scale also predicted per sample, as the official code does (scale_head=true: log b =
#      the per-step log_scale + an MLP of each iteration's trajectory token, zero-initialised; training only)
#   t: (j) with 3 temporal segments per iteration (segments=3, as the official code's seg_num: each 10-step piece
#      gets its own topology, attention stage and deltas; ~2x the training time of j)
#   u: (j) with 2 temporal segments (segments=2)
#   v: (j) with 2 T-T/T-L layers per iteration (layers_per_iter=2; row h measured it with the Huber loss)
#   w: (j) plus the loss of every agent's own best mode (marginal_weight=1: one winner per agent as well as the
#      joint winner per scene, so every agent's best trajectory gets a gradient, not only those of the best world)
#   x: (w) with attention over each agent's own K modes (mode_attention: a mode can read the agent's others)
#   y: (j) with the deltas in each step's direction of travel along the input mode (delta_frame=path: along-track
#      and cross-track outputs; most of the remaining end-point error is along the track)
# Every row pins its loss (the shipped configuration's loss changed to laplace in 0.4.0; rows a-i: Huber).
# (The shipped recipe, model/configs/refiner.json, trains on all training scenes and mixes the two inputs.)
# Usage: scripts/gonogo.sh a|b|c|d|e|f|g|h|b2|i|j|k|l|m|n|o|p|q|r|s|t|u|v|w|x|y [CPU]   (each run is resumable: the same command continues it)
set -euo pipefail
cd "$(dirname "$0")/.."
row=${1:?row a|b|c|d|e|f|g|h|b2|i|j|k|l|m|n|o|p|q|r|s|t|u|v|w|x|y}
cpu=${2:-0}
huber=(--set loss=huber --set loss_scale=false)
pinned=(--set topology=full --set lane_topk=8 --set tt_attention=edge_keys --set iters=3 "${huber[@]}")
old=("${pinned[@]}" --set context=false --set heads=4 --set shared_iterations=true)
laplace=(--set loss=laplace --set loss_scale=true)
distance=(--set loss=distance --set loss_scale=false)
case $row in
  a) name=a_today_insample;   pred=.cache/predictions/baseline; net=("${old[@]}") ;;
  b) name=b_context_insample; pred=.cache/predictions/baseline; net=("${pinned[@]}") ;;
  c) name=c_today_oof;        pred=.cache/predictions/oof;      net=("${old[@]}") ;;
  d) name=d_context_oof;      pred=.cache/predictions/oof;      net=("${pinned[@]}") ;;
  e) name=e_embed_insample;   pred=.cache/predictions/baseline_emb; net=("${pinned[@]}" --set mode_embed_dim=128) ;;
  f) name=f_modeattn_insample; pred=.cache/predictions/baseline; net=("${pinned[@]}" --set mode_attention=true) ;;
  g) name=g_scored_insample;  pred=.cache/predictions/baseline; net=("${pinned[@]}" --set regress=scored) ;;
  h) name=h_wide_insample;    pred=.cache/predictions/baseline; net=("${pinned[@]}" --set dim=128 --set layers_per_iter=2) ;;
  b2) name=b2_shipped_net_insample; pred=.cache/predictions/baseline; net=("${huber[@]}") ;;
  i) name=i_huber0.1_insample; pred=.cache/predictions/baseline; net=("${huber[@]}" --set huber_beta=0.1) ;;
  j) name=j_laplace_insample;  pred=.cache/predictions/baseline; net=("${laplace[@]}") ;;
  k) name=k_distance_insample; pred=.cache/predictions/baseline; net=("${distance[@]}") ;;
  l) name=l_laplace_huber_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set huber_mix=1.0) ;;
  m) name=m_distance_fde10_insample; pred=.cache/predictions/baseline; net=("${distance[@]}" --set final_weight=10) ;;
  n) name=n_laplace_lr1e-3_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set lr=0.001) ;;
  o) name=o_laplace_augment_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set augment_prob=0.5) ;;
  p) name=p_laplace_modeattn_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set mode_attention=true) ;;
  q) name=q_laplace_dropout0_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set dropout=0) ;;
  r) name=r_laplace_embed_insample; pred=.cache/predictions/baseline_emb; net=("${laplace[@]}" --set mode_embed_dim=128) ;;
  s) name=s_laplace_sample_scale_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set scale_head=true) ;;
  t) name=t_laplace_segments3_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set segments=3) ;;
  u) name=u_laplace_segments2_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set segments=2) ;;
  v) name=v_laplace_2layers_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set layers_per_iter=2) ;;
  w) name=w_laplace_marginal1_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set marginal_weight=1.0) ;;
  x) name=x_laplace_marginal1_modeattn_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set marginal_weight=1.0 --set mode_attention=true) ;;
  y) name=y_laplace_pathframe_insample; pred=.cache/predictions/baseline; net=("${laplace[@]}" --set delta_frame=path) ;;
  *) echo "unknown row $row" >&2; exit 2 ;;
esac
exec taskset -c "$cpu" .venv/bin/srefiner train-refiner --pred-dir "$pred" --max-train-scenes 20000 \
  --max-val-scenes 1000 --epochs 3 --set mix_prob=0 --resume --out "runs/gonogo/$name" "${net[@]}"
