#!/usr/bin/env bash
# RUSTC_WORKSPACE_WRAPPER for the mutation pass (scripts/mutants.sh): compile the crate
# incrementally, and if that fails, compile it again whole before saying it failed.
#
# An incremental build rebuilds only the codegen units a mutant touched (a few seconds instead of a
# whole-crate build per mutant), but rustc's incremental mode at opt-level > 0 has failed to link
# here ("undefined hidden symbol") after mutations were made and undone in the same tree. A build
# that fails incrementally is retried without incremental state, and that state is removed, so a
# mutant is unviable only if it fails to compile whole.
#
# usage (by cargo): rustc-whole-on-failure.sh RUSTC ARGS...
set -u
incremental=""
whole=()
next_is_codegen=0
for a in "$@"; do
  if [ $next_is_codegen = 1 ]; then
    next_is_codegen=0
    case "$a" in
      incremental=*) incremental=${a#incremental=}; unset 'whole[${#whole[@]}-1]'; continue ;;
    esac
  fi
  case "$a" in
    -C) next_is_codegen=1 ;;
    -Cincremental=*) incremental=${a#-Cincremental=}; continue ;;
  esac
  whole+=("$a")
done
# Not an incremental compile (a probe such as `rustc -vV`, or incremental off): run as asked.
[ -z "$incremental" ] && exec "$@"

# The first attempt's output is held back: cargo must not see the errors of a build that the
# whole build then passes. (Its artifact notices come late, which only delays pipelining.)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if "$@" >"$tmp/out" 2>"$tmp/err"; then
  cat "$tmp/out"
  cat "$tmp/err" >&2
  exit 0
fi
echo "rustc-whole-on-failure: incremental build failed; building whole (state in $incremental removed)" >&2
rm -rf "$incremental"
exec "${whole[@]}"
