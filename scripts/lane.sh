#!/usr/bin/env bash
# A queue of long training runs, one at a time, for a core of its own ("a lane"): the runs that
# no grid covers (extra seeds, profiles, diagnoses), kept going in the background across rebuilds.
#
# usage: scripts/lane.sh DIR NAME
#   DIR/hyar         the binary the lane runs (copy it there: a rebuild must not change a queued run)
#   DIR/NAME.queue   one run per line: `ENV ALGO SEED OUT [EXTRA ARGS...]`, `#` starts a comment;
#                    OUT `-` means DIR/long/ENV/ALGO/seedSEED. Re-read before each run, so lines
#                    can be added or reordered while the lane runs. A fork is the line
#                    `fork - - OUT --from SRC [--at STEP] --steps N [--set KEY=VALUE ...]`
#                    (`hyar fork`, which resumes an interrupted fork under the same line).
#   DIR/NAME.log     what the lane did, one line per run started or finished
#
# A run whose OUT holds final.json is done and skipped; one with a checkpoint is resumed from it
# (`hyar train` resumes an OUT that holds one). A run that fails stops the lane: a bad line must
# not burn through the queue. Start with `nohup scripts/lane.sh DIR NAME >> DIR/NAME.out 2>&1 &`.
#
# LANE_LAST_START (environment, any time `date -d` reads, e.g. 11:20): start no run after it, so a
# machine that is about to be taken away does not begin runs it cannot finish (the lane exits and its
# core goes to whatever else is waiting). Read before each run, from DIR/NAME.last-start if that file
# exists (so it can be changed while the lane runs), else from the environment.
set -euo pipefail
dir=${1:?usage: lane.sh DIR NAME}
name=${2:?usage: lane.sh DIR NAME}
bin=$dir/hyar
queue=$dir/$name.queue
log=$dir/$name.log
[ -x "$bin" ] || { echo "lane: no binary at $bin (copy target/release/hyar there)" >&2; exit 2; }
[ -f "$queue" ] || { echo "lane: no queue at $queue" >&2; exit 2; }

# The first line of the queue whose run is not finished, or nothing.
next() {
  while read -r env algo seed out extra; do
    [ -z "${env:-}" ] && continue
    case $env in \#*) continue ;; esac
    [ "$out" = - ] && out=$dir/long/$env/$algo/seed$seed
    [ -f "$out/final.json" ] && continue
    echo "$env $algo $seed $out ${extra:-}"
    return
  done < "$queue"
}

while true; do
  line=$(next)
  [ -z "$line" ] && { echo "$(date -Is) queue empty" >> "$log"; exit 0; }
  last=${LANE_LAST_START:-}
  [ -f "$dir/$name.last-start" ] && last=$(cat "$dir/$name.last-start")
  if [ -n "$last" ]; then
    limit=$(date -d "$last" +%s) || { echo "lane: cannot read the time '$last'" >&2; exit 2; }
    if [ "$(date +%s)" -gt "$limit" ]; then
      echo "$(date -Is) past the last start time ($last): not starting $line" >> "$log"
      exit 0
    fi
  fi
  read -r env algo seed out extra <<< "$line"
  mkdir -p "$out"
  echo "$(date -Is) start $line" >> "$log"
  rc=0
  # shellcheck disable=SC2086 # the extra arguments are split on purpose
  if [ "$env" = fork ]; then
    "$bin" fork --out "$out" --quiet $extra || rc=$?
  else
    "$bin" train --env "$env" --algo "$algo" --seed "$seed" --out "$out" --quiet $extra || rc=$?
  fi
  if [ $rc != 0 ]; then
    echo "$(date -Is) FAILED (exit $rc) $line" >> "$log"
    exit 1
  fi
  echo "$(date -Is) done $env $algo $seed $out" >> "$log"
done
