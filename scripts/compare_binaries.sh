#!/usr/bin/env bash
# Compare two garcia-twin binaries on every shipped one-robot scenario (a
# fleet file, with [[robots]], is skipped), both models:
# `run --json --no-record` (minus real_time_factor) and the `--csv` trace.
# Usage: scripts/compare_binaries.sh OLD NEW [SCENARIO_DIR]
# (e.g. a copy of the binary before a change, and target/release/garcia-twin).
# Prints each scenario and model that differs; exit status 1 if any does.
set -u
old=$1 new=$2 dir=${3:-scenarios}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
same=0 differ=0
strip() { python3 -c 'import json,sys; d=json.load(sys.stdin); d.pop("real_time_factor",None); print(json.dumps(d,sort_keys=True))'; }
while IFS= read -r sc; do
  for model in dynamic kinematic; do
    for b in old new; do
      bin=${!b}
      "$bin" run "$sc" --model "$model" --json --no-record --csv "$tmp/$b.csv" \
        >"$tmp/$b.json" 2>"$tmp/$b.err"
      echo "exit $?" >>"$tmp/$b.err"
      strip <"$tmp/$b.json" >"$tmp/$b.sum" 2>/dev/null || cp "$tmp/$b.json" "$tmp/$b.sum"
      [ -f "$tmp/$b.csv" ] || : >"$tmp/$b.csv"
    done
    if cmp -s "$tmp/old.sum" "$tmp/new.sum" && cmp -s "$tmp/old.csv" "$tmp/new.csv" \
       && cmp -s "$tmp/old.err" "$tmp/new.err"; then
      same=$((same + 1))
    else
      differ=$((differ + 1)); echo "DIFFERS: $sc --model $model"
    fi
    rm -f "$tmp"/*.csv
  done
done < <(find "$dir" -name '*.toml' | sort | while IFS= read -r f; do grep -q '^\[\[robots\]\]' "$f" || echo "$f"; done)
echo "identical: $same, different: $differ"
[ "$differ" -eq 0 ]
