#!/usr/bin/env bash
# Side-by-side benchmark of settle-N (shared/bench/settle.md): dem at 1 and 2 threads, LAMMPS
# (pair gran/hooke) and LIGGGHTS 3.8 (hooke/stiffness), one process each, in one run on one
# machine. Peers from Debian: apt-get install lammps liggghts. Prints a Markdown table.
#   examples/peers/run_benchmarks.sh [N ...]      (default: 1000 8000 64000)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
dem="$root/target/release/dem"
[ -x "$dem" ] || (cd "$root" && cargo build --release)
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000 8000 64000)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
mps() { awk -v n="$1" -v s="$2" -v t="$3" 'BEGIN { printf "%.1f", n * s / t / 1e6 }'; }
echo "| code | $(printf 'settle-%s | ' "${sizes[@]}")"
echo "|---|$(printf -- '---|%.0s' "${sizes[@]}")"
for threads in 1 2; do
    row="| dem ($threads thread$([ "$threads" = 1 ] || echo s)) |"
    for n in "${sizes[@]}"; do
        line=$("$dem" bench "settle-$n" --threads "$threads" 2>/dev/null | grep "^settle-")
        row="$row $(echo "$line" | awk '{ printf "%.1f M", $6 }') |"
    done
    echo "$row"
done
for code in lammps liggghts; do
    exe=$([ "$code" = lammps ] && echo lmp || echo liggghts)
    input="$here/settle.$([ "$code" = lammps ] && echo lmp || echo liggghts)"
    if ! command -v "$exe" >/dev/null; then
        echo "| $code (not installed) |"
        continue
    fi
    row="| $code (1 process) |"
    for n in "${sizes[@]}"; do
        side=$(awk -v n="$n" 'BEGIN { printf "%d", n ^ (1 / 3) + 0.5 }')
        python3 "$here/make_settle_data.py" "$side" > "settle-$n.data"
        t=$("$exe" -var N "$n" -in "$input" 2>&1 | awk '/^Loop time of/ { print $4 }')
        row="$row $(mps "$n" 10000 "$t") M |"
    done
    echo "$row"
done
