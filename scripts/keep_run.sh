#!/usr/bin/env bash
# Keeps a finished run in the repository: copies what results/ holds of a run (config.toml, eval.csv,
# final.json, and fork.json for a fork) from its run directory to DEST, and writes DEST/windows.csv, the
# per-10k-steps figures of its progress.csv (`scripts/windows.py RUN --every 10000 --csv`, the run column
# dropped), since progress.csv itself is not kept. DEST is results/runs/[<profile>/]<env>/<algo>/seed<k> for
# the tables (`hyar reproduce --summarise-only --runs results/runs --results results` then reads it).
#
# usage: scripts/keep_run.sh RUN DEST
#
# A run without final.json is refused (exit 2): an unfinished run is not kept. A DEST that already holds a
# run is never overwritten: the same run again is a no-op (exit 0), another run is refused (exit 1), naming
# the file that differs. The files are written to a temporary folder beside DEST and moved into place
# only when all are there, so an interrupted call leaves no half-kept run.
set -euo pipefail
run=${1:?usage: keep_run.sh RUN DEST}
dest=${2:?usage: keep_run.sh RUN DEST}
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

files=(config.toml eval.csv final.json)
for f in "${files[@]}"; do
  [ -f "$run/$f" ] || { echo "keep_run: $run has no $f: not a finished run" >&2; exit 2; }
done
[ -f "$run/fork.json" ] && files+=(fork.json)

if [ -e "$dest" ]; then
  [ -f "$dest/final.json" ] || { echo "keep_run: $dest exists and holds no run; remove it or choose another" >&2; exit 1; }
  for f in "${files[@]}"; do
    cmp -s "$run/$f" "$dest/$f" || { echo "keep_run: $dest holds another run ($f differs); not overwritten" >&2; exit 1; }
  done
  echo "keep_run: $dest already holds this run"
  exit 0
fi

mkdir -p "$(dirname "$dest")"
tmp=$(mktemp -d "$dest.partial.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
cp "${files[@]/#/$run/}" "$tmp/"
python3 "$here/windows.py" "$run" --every 10000 --csv | cut -d, -f2- > "$tmp/windows.csv"
mv "$tmp" "$dest"
trap - EXIT
echo "keep_run: kept $run in $dest"
