#!/usr/bin/env bash
# A mutation pass (docs/mutation-testing.md) that can be stopped at any point and resumed where it
# stopped: `make mutants [SHARD=k/n]` calls this.
#
# cargo-mutants mutates a git worktree of HEAD kept under target/mutants/tree (in place, so its
# built dependencies survive from one call to the next and a resumed pass rebuilds only the crate,
# not incrementally: see Cargo.toml's [profile.mutants]), and with --iterate skips every mutant an
# earlier call of the same pass caught or found unviable. A call killed outright can leave one mutated file behind: the tree is reset to HEAD
# before each call. The pass tests the committed HEAD, not uncommitted edits.
#
# usage: scripts/mutants.sh [k/n]      (environment: MUTANTS_TREE, a worktree path to use instead)
#        scripts/mutants.sh --summary [k/n]   (per-file counts of the pass so far)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
summary=0
if [ "${1:-}" = --summary ]; then summary=1; shift; fi
shard=${1:-}
if [ -n "$shard" ] && ! [[ "$shard" =~ ^[0-9]+/[1-9][0-9]*$ ]]; then
  echo "mutants: SHARD must be k/n with 0 <= k < n (round-robin: every n-th mutant from the k-th), not '$shard'" >&2
  exit 2
fi
if [ -n "$shard" ] && [ "${shard%/*}" -ge "${shard#*/}" ]; then
  echo "mutants: SHARD $shard: k must be below n (shards are numbered 0 to n-1)" >&2
  exit 2
fi
name=all
[ -n "$shard" ] && name=${shard/\//-of-}
out=$root/target/mutants/$name
list=$out/mutants.out

if [ $summary = 1 ]; then
  [ -d "$list" ] || { echo "mutants: no pass '$name' yet ($list)" >&2; exit 1; }
  # caught / missed / unviable / timeout per file, over every call of the pass so far.
  for f in caught previously_caught missed unviable previously_unviable timeout; do
    [ -f "$list/$f.txt" ] && sed "s/^/${f#previously_} /" "$list/$f.txt"
  done | awk '{ split($2, p, ":"); files[p[1]] = 1; n[p[1], $1]++; t[$1]++ }
    END {
      for (f in files) printf "%-28s %7d %7d %9d %8d\n", f, n[f, "caught"], n[f, "missed"], n[f, "unviable"], n[f, "timeout"]
      printf "~total %d %d %d %d\n", t["caught"], t["missed"], t["unviable"], t["timeout"]
    }' | sort | awk '
    /^~total/ {
      printf "%-28s %7d %7d %9d %8d\n", "total", $2, $3, $4, $5
      v = $2 + $3 + $5
      if (v > 0) printf "caught (timeouts counted as caught): %.1f %% of %d viable\n", 100 * ($2 + $5) / v, v
      next
    }
    NR == 1 { printf "%-28s %7s %7s %9s %8s\n", "file", "caught", "missed", "unviable", "timeout" }
    { print }'
  exit 0
fi

command -v cargo-mutants >/dev/null 2>&1 || cargo install --locked cargo-mutants
tree=${MUTANTS_TREE:-$root/target/mutants/tree}
rev=$(git -C "$root" rev-parse HEAD)
if [ ! -e "$tree/.git" ]; then
  mkdir -p "$(dirname "$tree")"
  git -C "$root" worktree prune # a tree deleted with target/ (cargo clean) is still registered
  git -C "$root" worktree add --quiet --detach "$tree" "$rev"
fi
git -C "$tree" checkout --quiet --force --detach "$rev"
git -C "$tree" clean -fdq --exclude=/target
iterate=()
[ -f "$list/outcomes.json" ] && iterate=(--iterate)
mkdir -p "$out"
cd "$tree"
cargo mutants --in-place --profile mutants --no-shuffle \
  --file 'src/nn/**' --file 'src/repr/**' --file src/agents/td3.rs --file src/agents/ddpg.rs \
  --file src/agents/networks.rs \
  ${shard:+--shard "$shard" --sharding round-robin} "${iterate[@]}" --output "$out" \
  -- --lib --test gradient_audit --test repr_behaviour --test properties
