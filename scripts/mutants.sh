#!/usr/bin/env bash
# A mutation pass (docs/mutation-testing.md) that can be stopped at any point and resumed where it
# stopped: `make mutants [SHARD=k/n]` calls this.
#
# cargo-mutants mutates a git worktree of HEAD kept under target/mutants/tree (in place, so its
# built dependencies and incremental state survive from one call to the next), and with --iterate
# skips every mutant an earlier call of the pass caught or found unviable. A call killed outright
# can leave one mutated file behind: the tree is reset to HEAD before each call. The pass tests the
# committed HEAD, not uncommitted edits.
#
# A shard is fixed once, from the whole list: cargo-mutants drops the mutants --iterate skips
# before it shards, so `--shard k/n --iterate` would pick every n-th of what is left, a different
# set on every call. Here the shard's names are listed without --iterate and selected by exact name.
#
# Every call's lists are kept in the repository, under results/mutants/<call>/ (names only, a few
# kB), so that the pass survives the machine: a fresh clone seeds --iterate from them and the
# summary reads them. Commit them (`--record` copies a running call's lists there first).
#
# usage: scripts/mutants.sh [k/n]              run (or resume) the pass, or one shard of it
#        scripts/mutants.sh --summary [k/n]    per-file counts of each mutant's latest outcome
#        scripts/mutants.sh --record           copy the current call's lists to results/mutants/
# environment: MUTANTS_TREE, a worktree path to use instead of target/mutants/tree;
#   MUTANTS_FILES, globs (space-separated) to mutate instead of the whole set, e.g. 'src/nn/**';
#   MUTANTS_SKIP_MISSED=1, skip the mutants whose latest recorded outcome is missed (already
#   judged in docs/mutation-testing.md) instead of trying them again first
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
summary=0
record=0
if [ "${1:-}" = --summary ]; then summary=1; shift; fi
if [ "${1:-}" = --record ]; then record=1; shift; fi
shard=${1:-}
if [ -n "$shard" ] && ! [[ "$shard" =~ ^[0-9]+/[1-9][0-9]*$ ]]; then
  echo "mutants: SHARD must be k/n with 0 <= k < n (round-robin: every n-th mutant from the k-th), not '$shard'" >&2
  exit 2
fi
if [ -n "$shard" ] && [ "${shard%/*}" -ge "${shard#*/}" ]; then
  echo "mutants: SHARD $shard: k must be below n (shards are numbered 0 to n-1)" >&2
  exit 2
fi
# One pass, whatever the shard: every call's outcomes go to the same place, so a mutant one shard
# (or the whole set) has caught is skipped by every later call, and a summary of any selection
# reads them all.
out=$root/target/mutants/pass
list=$out/mutants.out
records=$root/results/mutants
tree=${MUTANTS_TREE:-$root/target/mutants/tree}

# Copy the current call's lists to its record (the call's name is the time it started). A call
# stopped before its first outcome has nothing to keep.
save_call() {
  [ -f "$out/call" ] || return 0
  [ -n "$(cat "$list"/{caught,missed,unviable,timeout}.txt 2>/dev/null)" ] || return 0
  local dest
  dest=$records/$(cat "$out/call")
  mkdir -p "$dest"
  for f in caught missed unviable timeout; do
    if [ -f "$list/$f.txt" ]; then sort "$list/$f.txt" > "$dest/$f.txt"; else : > "$dest/$f.txt"; fi
  done
}
# Every outcome in the lists of the directories given, oldest first, as `<kind> <mutant>` lines.
outcomes() {
  for d in "$@"; do
    for f in caught missed unviable timeout; do
      if [ -f "$d/$f.txt" ]; then sed "s/^/$f /" "$d/$f.txt"; fi
    done
  done
}
records_oldest_first() { ls -d "$records"/*/ 2>/dev/null | sort; }

if [ $record = 1 ]; then
  save_call
  echo "mutants: lists of every call so far in $records"
  exit 0
fi

# What is mutated, and the tests that judge each mutant. The test targets go to every cargo call
# (--cargo-arg), so the build step builds only them (and the binary, which cargo builds for any
# integration test), not the other 14 integration tests.
files=(--file 'src/nn/**' --file 'src/repr/**' --file src/agents/td3.rs --file src/agents/ddpg.rs
  --file src/agents/networks.rs)
if [ -n "${MUTANTS_FILES:-}" ]; then
  files=()
  set -f # the globs are cargo-mutants', not the shell's
  for g in $MUTANTS_FILES; do files+=(--file "$g"); done
  set +f
fi
tests=(--cargo-arg=--lib --cargo-arg=--test=gradient_audit --cargo-arg=--test=repr_behaviour
  --cargo-arg=--test=properties)

# The pass's mutants by name, one per line, in cargo-mutants' order, for the source in directory $1.
pass_names() {
  if [ -n "$shard" ]; then
    cargo mutants --list --no-shuffle "${files[@]}" --shard "$shard" --sharding round-robin --dir "$1"
  else
    cargo mutants --list --no-shuffle "${files[@]}" --dir "$1"
  fi
}

if [ $summary = 1 ]; then
  [ -d "$list" ] || ls -d "$records"/*/ >/dev/null 2>&1 ||
    { echo "mutants: no outcomes yet ($list, $records)" >&2; exit 1; }
  src=$tree
  [ -e "$tree/.git" ] || src=$root
  # Each mutant's latest outcome over every call of the pass (the records, oldest first, then the
  # running call's lists), counted per file for the mutants the source has now (a name carries its
  # line and column, so an outcome of an older revision whose lines have moved is not counted).
  {
    pass_names "$src" | sed 's/^/name /'
    # shellcheck disable=SC2046 # one directory per line, no spaces in the paths
    outcomes $(records_oldest_first) "$list"
  } | awk '
    { kind = $1; m = substr($0, length(kind) + 2) }
    kind == "name" { order[++n] = m; next }
    { last[m] = kind }
    END {
      for (i = 1; i <= n; i++) {
        m = order[i]; split(m, p, ":"); f = p[1]; files[f] = 1
        k = (m in last) ? last[m] : "untested"
        c[f, k]++; t[k]++
      }
      for (f in files) printf "%-28s %7d %7d %9d %8d %9d\n", f, c[f, "caught"], c[f, "missed"], c[f, "unviable"], c[f, "timeout"], c[f, "untested"]
      printf "~total %d %d %d %d %d\n", t["caught"], t["missed"], t["unviable"], t["timeout"], t["untested"]
    }' | sort | awk '
    NR == 1 { printf "%-28s %7s %7s %9s %8s %9s\n", "file", "caught", "missed", "unviable", "timeout", "untested" }
    /^~total/ {
      printf "%-28s %7d %7d %9d %8d %9d\n", "total", $2, $3, $4, $5, $6
      v = $2 + $3 + $5
      if (v > 0) printf "caught (timeouts counted as caught): %.1f %% of %d viable\n", 100 * ($2 + $5) / v, v
      next
    }
    { print }'
  exit 0
fi

command -v cargo-mutants >/dev/null 2>&1 || cargo install --locked cargo-mutants
rev=$(git -C "$root" rev-parse HEAD)
if [ ! -e "$tree/.git" ]; then
  mkdir -p "$(dirname "$tree")"
  git -C "$root" worktree prune # a tree deleted with target/ (cargo clean) is still registered
  git -C "$root" worktree add --quiet --detach "$tree" "$rev"
fi
git -C "$tree" checkout --quiet --force --detach "$rev"
git -C "$tree" clean -fdq --exclude=/target
select=()
if [ -n "$shard" ]; then
  # Exact names as regexes, the regex syntax's meta characters escaped. (cargo-mutants 27.1 does
  # not filter its "delete field" mutants by name: those few join a shard's call until caught.)
  mapfile -t select < <(pass_names "$tree" |
    sed -e 's/[][\\.+*?(){}|^$#&~-]/\\&/g' -e 's/^/--re=^/' -e 's/$/$/')
  [ ${#select[@]} -gt 0 ] || { echo "mutants: shard $shard is empty" >&2; exit 1; }
fi
# cargo-mutants keeps only the last call's lists (it moves mutants.out aside): keep each call's.
save_call
mkdir -p "$out"
# Every call: --iterate skips the mutants whose latest recorded outcome is caught or unviable, on
# top of what this pass's own lists hold. The records matter for a fresh clone (no output directory)
# and for a shard run from a second clone (its outcomes reach this pass only through the records).
if ls -d "$records"/*/ >/dev/null 2>&1; then
  mkdir -p "$list"
  touch "$list/previously_caught.txt"
  # shellcheck disable=SC2046 # as above
  outcomes $(records_oldest_first) | awk '{ kind = $1; m = substr($0, length(kind) + 2); last[m] = kind }
    END { for (m in last) if (last[m] == "caught" || last[m] == "unviable") print m }' |
    sort -u - "$list/previously_caught.txt" > "$out/seed.txt"
  mv "$out/seed.txt" "$list/previously_caught.txt"
  echo "mutants: seeded --iterate with $(wc -l < "$list/previously_caught.txt") recorded outcomes"
fi
# Missed mutants are tried again by default (a test added since may catch them); with
# MUTANTS_SKIP_MISSED they join --iterate's skip list for this call. cargo-mutants carries that list
# over to the next call, so a call without the option takes them out again.
if [ -f "$list/previously_caught.txt" ] && ls -d "$records"/*/ >/dev/null 2>&1; then
  # shellcheck disable=SC2046 # as above
  outcomes $(records_oldest_first) | awk '{ kind = $1; m = substr($0, length(kind) + 2); last[m] = kind }
    END { for (m in last) if (last[m] == "missed") print m }' | sort > "$out/latest-missed.txt"
  if [ "${MUTANTS_SKIP_MISSED:-0}" = 1 ]; then
    sort -u "$list/previously_caught.txt" "$out/latest-missed.txt" > "$out/skip.txt"
    echo "mutants: skipping $(wc -l < "$out/latest-missed.txt") mutants last recorded missed"
  else
    sort -u "$list/previously_caught.txt" | comm -23 - "$out/latest-missed.txt" > "$out/skip.txt"
  fi
  mv "$out/skip.txt" "$list/previously_caught.txt"
fi
# --iterate as soon as the pass has an output directory: a call killed before its first outcome
# leaves no outcomes.json, but its previously_caught.txt must still carry over.
iterate=()
[ -d "$list" ] && iterate=(--iterate)
date -u +%Y%m%d-%H%M%S > "$out/call"
cd "$tree"
# Each mutant rebuilds only the codegen units it touched; a failed incremental build is retried
# whole, so incremental state never makes a mutant unviable (scripts/rustc-whole-on-failure.sh).
CARGO_INCREMENTAL=1 RUSTC_WORKSPACE_WRAPPER=$root/scripts/rustc-whole-on-failure.sh \
  cargo mutants --in-place --profile mutants --no-shuffle "${files[@]}" "${select[@]}" \
  "${iterate[@]}" --output "$out" "${tests[@]}"
