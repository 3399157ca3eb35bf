#!/usr/bin/env bash
# Side-by-side benchmark of settle-N (shared/bench/settle.md: dilute, frictionless) and chute-N
# (shared/bench/chute.md: dense, frictional, rotating): dem at 1 and 2 threads, LAMMPS (pair
# gran/hooke, gran/hooke/history) and LIGGGHTS 3.8 (hooke/stiffness) at 1 and 2 MPI ranks, on one
# machine, each code from the same state. Prints Markdown tables: particle-steps per second
# (moving particles only: chute-N's fixed base does not count), the speed-up of 2 threads/ranks
# over 1, and the end states (contacts per particle, translational and rotational kinetic energy,
# mean height), which agree between the codes statistically, not bit for bit.
#
#   examples/peers/run_benchmarks.sh [--repeat K] [--steps S] [SCENE ...]
#
# SCENE: settle-N (N a cube), chute-N, or a bare N for settle-N; default: settle-1000 settle-8000
# settle-64000 chute-8000 chute-64000. --repeat K (or REPEAT=K): K rounds, each running every
# code and rank count of a scene one after the other, so the codes alternate; the tables give the
# medians (and the spread). --steps S (or STEPS=S): S timed steps instead of 10000 (a quick check).
# DEM_BENCH_CACHE=DIR: where dem caches chute-N's developed flow (default: dem bench's own,
# $TMPDIR/dem-bench-cache), made once and reused: the peers start from the same state, converted
# by make_chute_data.py. DEM=PATH: the dem binary (default: target/release/dem, built if absent).
# DEM_MPI=PATH: a dem built with `--features mpi`, run on 2 ranks of one thread too, and beside
# it two one-thread runs of DEM at once (their speeds summed: what the two cores give two
# independent jobs at that time, the most two ranks could get from them).
# Peers from Debian: apt-get install lammps liggghts openmpi-bin; a missing one prints
# "(not installed)".
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
dem="${DEM:-$root/target/release/dem}"
# the binaries run from a work directory: a relative path is taken from where the script started
abs() { case "$1" in /*|"") echo "$1" ;; */*) echo "$PWD/$1" ;; *) echo "$1" ;; esac; }
dem=$(abs "$dem")
DEM_MPI=$(abs "${DEM_MPI:-}")
repeat="${REPEAT:-1}"
steps="${STEPS:-}"
scenes=()
while [ $# -gt 0 ]; do
    case "$1" in
        --repeat) repeat="$2"; shift 2 ;;
        --repeat=*) repeat="${1#*=}"; shift ;;
        --steps) steps="$2"; shift 2 ;;
        --steps=*) steps="${1#*=}"; shift ;;
        -h|--help) sed -n '2,23p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        settle-*|chute-*) scenes+=("$1"); shift ;;
        *[!0-9]*|'') echo "unknown argument '$1' (see --help)" >&2; exit 2 ;;
        *) scenes+=("settle-$1"); shift ;;
    esac
done
[ ${#scenes[@]} -gt 0 ] || scenes=(settle-1000 settle-8000 settle-64000 chute-8000 chute-64000)
mapfile -t scenes < <(printf '%s\n' "${scenes[@]}" | awk '!seen[$0]++')
[ -x "$dem" ] || (cd "$root" && cargo build --release)
cache="${DEM_BENCH_CACHE:-${TMPDIR:-/tmp}/dem-bench-cache}"
mkdir -p "$cache"
cache="$(cd "$cache" && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"

codes=(dem lammps liggghts)
# DEM_MPI: the MPI build (on 1 and 2 ranks) and dem-pair, two one-thread runs at once
[ -z "${DEM_MPI:-}" ] || codes=(dem dem-pair dem-mpi lammps liggghts)
ranks=(1 2)
label() { case "$1" in dem|dem-pair) echo dem ;; dem-mpi) echo "dem (MPI)" ;; lammps) echo LAMMPS ;; liggghts) echo LIGGGHTS ;; esac; }
exe_of() { case "$1" in dem|dem-pair) echo "$dem" ;; dem-mpi) echo "${DEM_MPI:-}" ;; lammps) echo lmp ;; liggghts) echo liggghts ;; esac; }
# the code whose one thread or rank a row's speed-up is over
base_of() { case "$1" in dem-mpi|dem-pair) echo dem ;; *) echo "$1" ;; esac; }
installed() { command -v "$(exe_of "$1")" >/dev/null 2>&1; }
# the MPI build on one rank is the serial run: measured and shown as dem's one thread; a pair
# is two runs
shown() { case "$1" in dem-mpi) [ "$2" != 1 ] ;; dem-pair) [ "$2" = 2 ] ;; *) true ;; esac; }
mpi=(mpirun)
[ "$(id -u)" != 0 ] || mpi+=(--allow-run-as-root)
[ "$(nproc)" -ge 2 ] || mpi+=(--oversubscribe)
n_of() { echo "${1#*-}"; }
steps_of() { echo "${steps:-10000}"; }

# the peers' data file of a scene (once per scene)
prepare() {
    local scene=$1 n
    n=$(n_of "$scene")
    case "$scene" in
        settle-*)
            local side
            side=$(awk -v n="$n" 'BEGIN { printf "%d", n ^ (1 / 3) + 0.5 }')
            python3 "$here/make_settle_data.py" "$side" > "$scene.data"
            ;;
        chute-*)
            # dem develops the flow once (or finds it in the cache) and says where it is
            local log restart
            for _ in 1 2; do
                log=$("$dem" bench "$scene" --steps 1 --model-steps 0 --cache "$cache" 2>&1 >/dev/null || true)
                restart=$(echo "$log" | sed -n 's/.*the developed state of .* from \(.*\.restart\)$/\1/p')
                [ -z "$restart" ] || break
            done
            if [ -z "$restart" ] || [ ! -f "${restart%.restart}.data" ]; then
                echo "$scene: no developed state from dem: $log" >&2
                return 1
            fi
            echo "  $scene: developed state ${restart%.restart}.data" >&2
            python3 "$here/make_chute_data.py" "${restart%.restart}.data" > "$scene.data"
            ;;
    esac
}

# one run; prints "mps contacts etrans erot zmean" (mps in M particle-steps/s), or nothing
run_one() {
    local code=$1 r=$2 scene=$3 n s out
    n=$(n_of "$scene")
    s=$(steps_of)
    if [ "$code" = dem-pair ]; then
        # r one-thread runs at once: the sum of their speeds, the first one's end state
        local k lines=()
        for k in $(seq 1 "$r"); do run_one dem 1 "$scene" > "pair.$k" & done
        wait
        for k in $(seq 1 "$r"); do lines+=("$(cat "pair.$k")"); rm -f "pair.$k"; done
        printf '%s\n' "${lines[@]}" | awk 'NF >= 5 { m += $1; k++; if (k == 1) rest = $2 " " $3 " " $4 " " $5 }
            END { if (k == '"$r"') printf "%.2f %s\n", m, rest }'
        return 0
    fi
    if [ "$code" = dem ] || [ "$code" = dem-mpi ]; then
        local layout=(--threads "$r")
        [ "$code" = dem ] || layout=(--threads 1 --ranks "$r")
        out=$("$(exe_of "$code")" bench "$scene" "${layout[@]}" --model-steps 0 --cache "$cache" ${steps:+--steps "$steps"} 2>&1) || return 0
        # the table's row: scene particles threads steps wall M-ps/s ns/ps contacts/p ...; the log's
        # "final kinetic energy E J (rotational R J), mean z Z m"
        echo "$out" | awk -v scene="$scene" '
            $1 == scene { mps = $6; c = $8 }
            /final kinetic energy/ { for (i = 1; i <= NF; i++) {
                if ($i == "energy") e = $(i + 1); if ($i == "(rotational") w = $(i + 1); if ($i == "z") z = $(i + 1) } }
            END { if (mps != "") printf "%s %s %s %s %s\n", mps, c, e, w, z }'
        return 0
    fi
    local input="$here/${scene%%-*}.$([ "$code" = lammps ] && echo lmp || echo liggghts)"
    local cmd=("$(exe_of "$code")" -var N "$n" -var steps "$s" -in "$input" -log none)
    [ "$r" = 1 ] || cmd=("${mpi[@]}" -np "$r" "${cmd[@]}")
    out=$("${cmd[@]}" 2>&1) || { echo "$code, $r ranks, $scene failed: $(echo "$out" | tail -3)" >&2; return 0; }
    # "Loop time of T on R procs ..." and the thermo line of the last step:
    # step atoms ke erot contacts zmean
    echo "$out" | awk -v n="$n" -v s="$s" '
        /^ *Step/ { header = 1; next }
        header && $1 == s && NF == 6 { e = $3; w = $4; c = $5; z = $6 }
        /^Loop time of/ { t = $4 }
        END { if (t != "") printf "%.2f %s %s %s %s\n", n * s / t / 1e6, c, e, w, z }'
}

# per scene, code and ranks: one line per round in $work/res/SCENE.CODE.R
mkdir -p res
ready=()
for scene in "${scenes[@]}"; do
    if prepare "$scene"; then ready+=("$scene"); fi
done
load_start=$(cut -d' ' -f1-3 /proc/loadavg)
for round in $(seq 1 "$repeat"); do
    echo "round $round of $repeat ..." >&2
    for scene in "${ready[@]}"; do
        for code in "${codes[@]}"; do
            installed "$code" || continue
            for r in "${ranks[@]}"; do
                [ "$code" = dem ] || [ "$r" = 1 ] || command -v mpirun >/dev/null || continue
                shown "$code" "$r" || continue
                line=$(run_one "$code" "$r" "$scene")
                echo "  $scene $code $r: ${line:-failed} (load $(cut -d' ' -f1 /proc/loadavg))" >&2
                [ -z "$line" ] || echo "$line" >> "res/$scene.$code.$r"
            done
        done
    done
done
load_end=$(cut -d' ' -f1-3 /proc/loadavg)

# the median (the lower middle value) of column $2 of file $1, or empty
median() { [ -s "$1" ] && awk -v c="$2" '{ print $c }' "$1" | sort -g | awk '{ v[NR] = $1 } END { print v[int((NR + 1) / 2)] }'; }
spread() { [ -s "$1" ] && awk -v c="$2" '{ print $c }' "$1" | sort -g | awk 'NR == 1 { lo = $1 } { hi = $1 } END { printf "%s–%s", lo, hi }'; }
# the median over the rounds of the ratio of 2 ranks' speed to 1 rank's, in the same round
speedup() {
    [ -s "$1" ] && [ -s "$2" ] || return 0
    paste -d' ' "$1" "$2" | awk 'NF >= 10 { print $6 / $1 }' | sort -g |
        awk '{ v[NR] = $1 } END { if (NR) printf "%.2f", v[int((NR + 1) / 2)] }'
}
ranks_label() {
    case "$1" in
        dem) echo "$2 thread$([ "$2" = 1 ] || echo s)" ;;
        dem-mpi) echo "$2 ranks × 1 thread" ;;
        dem-pair) echo "$2 one-thread runs at once (their sum)" ;;
        *) echo "$2 process$([ "$2" = 1 ] || echo es)" ;;
    esac
}

rev=$(cd "$root" && git rev-parse --short HEAD 2>/dev/null || echo unknown)
dirty=$(cd "$root" && git status --porcelain --untracked-files=no 2>/dev/null | grep -q . && echo " (with uncommitted changes)" || true)
cpu=$(lscpu 2>/dev/null | sed -n 's/^Model name: *//p' | head -1)
echo "$(date '+%Y-%m-%d %H:%M'), dem at $rev$dirty; $(nproc) cores ($cpu); load average $load_start at the start, $load_end at the end"
echo "$(steps_of) timed steps; median of $repeat round(s); M ps/s = million particle-steps per second of the moving particles"
for family in settle chute; do
    list=()
    for scene in "${ready[@]}"; do [ "${scene%%-*}" != "$family" ] || list+=("$scene"); done
    [ ${#list[@]} -gt 0 ] || continue
    echo
    echo "### $family-N: M particle-steps per second (higher is better; 2 threads/processes: their speed-up over 1)"
    echo
    echo "| code | $(printf '%s | ' "${list[@]}")"
    echo "|---|$(printf -- '---|%.0s' "${list[@]}")"
    for code in "${codes[@]}"; do
        if ! installed "$code"; then
            echo "| $(label "$code") (not installed) |$(printf ' |%.0s' "${list[@]}")"
            continue
        fi
        for r in "${ranks[@]}"; do
            shown "$code" "$r" || continue
            row="| $(label "$code"), $(ranks_label "$code" "$r") |"
            for scene in "${list[@]}"; do
                f="res/$scene.$code.$r"
                m=$(median "$f" 1 || true)
                cell="${m:-–}"
                if [ "$r" != 1 ] && [ -n "$m" ]; then
                    x=$(speedup "res/$scene.$(base_of "$code").1" "$f")
                    [ -z "$x" ] || cell="$cell (${x}×)"
                fi
                row="$row $cell |"
            done
            echo "$row"
        done
    done
    if [ "$repeat" -gt 1 ]; then
        echo
        echo "Spread over the $repeat rounds (M ps/s, lowest–highest):"
        echo
        echo "| code | $(printf '%s | ' "${list[@]}")"
        echo "|---|$(printf -- '---|%.0s' "${list[@]}")"
        for code in "${codes[@]}"; do
            installed "$code" || continue
            for r in "${ranks[@]}"; do
                shown "$code" "$r" || continue
                row="| $(label "$code"), $(ranks_label "$code" "$r") |"
                for scene in "${list[@]}"; do row="$row $(spread "res/$scene.$code.$r" 1 || echo –) |"; done
                echo "$row"
            done
        done
    fi
    echo
    echo "End states after the timed steps (the last round's runs; contacts per moving particle, kinetic energies of the moving particles):"
    echo
    echo "| scene | code | contacts/p (1 / 2 ranks) | E_trans, J (1 / 2) | E_rot, J (1 / 2) | mean z, m (1) |"
    echo "|---|---|---|---|---|---|"
    for scene in "${list[@]}"; do
        for code in "${codes[@]}"; do
            installed "$code" && [ "$code" != dem-pair ] || continue
            a="res/$scene.$(base_of "$code").1"; b="res/$scene.$code.2"
            col() { local x y; x=$([ -s "$a" ] && tail -1 "$a" | awk -v c="$1" '{ print $c }'); y=$([ -s "$b" ] && tail -1 "$b" | awk -v c="$1" '{ print $c }'); echo "${x:-–} / ${y:-–}"; }
            z=$([ -s "$a" ] && tail -1 "$a" | awk '{ print $5 }')
            echo "| $scene | $(label "$code") | $(col 2) | $(col 3) | $(col 4) | ${z:-–} |"
        done
    done
done
