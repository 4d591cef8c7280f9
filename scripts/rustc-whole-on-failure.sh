#!/usr/bin/env bash
# RUSTC_WORKSPACE_WRAPPER for the mutation pass (scripts/mutants.sh): compile the crate
# incrementally, and if that fails, compile it again whole before saying it failed.
#
# An incremental build rebuilds only the codegen units a mutant touched (a few seconds instead of a
# whole-crate build per mutant), but rustc's incremental mode at opt-level > 0 has failed to link
# here ("undefined hidden symbol") after mutations were made and undone in the same tree. A build
# that fails incrementally is retried without incremental state, so a mutant is unviable only if it
# fails to compile whole.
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
# A real compile error fails whole too, and leaves the incremental state as it was (rustc keeps
# no state from a failed session), so the next mutant still builds incrementally. Only a failure
# the whole build does not repeat means the state itself was bad: then it goes.
"${whole[@]}"
rc=$?
if [ $rc = 0 ]; then
  echo "rustc-whole-on-failure: the incremental build failed and the whole build passed; removed $incremental" >&2
  rm -rf "$incremental"
fi
exit $rc
