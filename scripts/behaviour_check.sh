#!/bin/bash
# Refactor check: short runs of all ten algorithms on Platform (and HyAR-TD3 on Hard Move 4) with the
# binary built from REV and with the working tree's, compared row by row (wall-clock column dropped).
# usage: scripts/behaviour_check.sh REV [STEPS]
# THREADS=N runs the working tree's side with --threads N (the old side on one thread).
# OLD_BIN=PATH uses that binary (one built from REV, e.g. a lane's copy) instead of building REV again.
set -euo pipefail
rev=${1:?usage: scripts/behaviour_check.sh REV [STEPS]}
steps=${2:-2000}
root=$(cd "$(dirname "$0")/.." && pwd)
work=${TMPDIR:-/tmp}/hyar-behaviour-$$
old=$work/old
mkdir -p "$work"
git -C "$root" worktree add --detach "$old" "$rev" >/dev/null
trap 'git -C "$root" worktree remove --force "$old"; rm -rf "$work"' EXIT
if [ -z "${OLD_BIN:-}" ]; then
  (cd "$old" && CARGO_TARGET_DIR="$root/target/oldtree" cargo build --release --quiet)
fi
(cd "$root" && cargo build --release --quiet)
# Copies, so a rebuild during the check changes neither side.
oldbin=$work/hyar-old
newbin=$work/hyar-new
cp "${OLD_BIN:-$root/target/oldtree/release/hyar}" "$oldbin"
cp "$root/target/release/hyar" "$newbin"
cases="platform:hppo platform:paddpg platform:pdqn platform:hhqn platform:hyar-ddpg platform:patd3
platform:pdqn-td3 platform:hhqn-td3 platform:hyar-td3 platform:mpdqn hard-move-4:hyar-td3"
fail=0
for c in $cases; do
  env=${c%%:*}; algo=${c##*:}
  extra=""
  # Hard Move's 5000 warm-up episodes dominate a short check; 200 still exercise the pre-training.
  [ "$env" = hard-move-4 ] && extra="--set hyar.warmup_episodes=200"
  for side in old new; do
    bin=$oldbin; cfg=$old/data/configs
    threads=""
    [ $side = new ] && { bin=$newbin; cfg=$root/data/configs; [ -n "${THREADS:-}" ] && threads="--threads $THREADS"; }
    "$bin" train $threads --env "$env" --algo "$algo" --seed 3 --steps "$steps" --set train.eval_every=500 \
      --set train.eval_episodes=5 $extra --out "$work/$side/$env-$algo" --config-dir "$cfg" --quiet >"$work/$side-$env-$algo.log" 2>&1 || { cat "$work/$side-$env-$algo.log"; exit 1; }
  done
  same=1
  for f in progress.csv eval.csv; do
    if ! cmp -s <(rev "$work/old/$env-$algo/$f" | cut -d, -f2- | rev) \
                <(rev "$work/new/$env-$algo/$f" | cut -d, -f2- | rev); then same=0; fi
  done
  rows=$(wc -l < "$work/new/$env-$algo/progress.csv")
  if [ $same = 1 ]; then echo "same      $env $algo ($rows progress rows)"; else echo "DIFFERENT $env $algo"; fail=1; fi
done
exit $fail
