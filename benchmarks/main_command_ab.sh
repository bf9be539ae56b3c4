#!/usr/bin/env bash
# The README's main command, `nox -s ex1 ex2 ex3 report`, timed after set-up for a baseline revision and
# for HEAD, one after the other on fresh clones (same machine state): per-session wall and CPU user
# seconds, the totals and their ratio. Usage: benchmarks/main_command_ab.sh BASELINE_REV [WORKDIR]
# (about 7 minutes on 2 cores; asserts nothing, prints; numba's cache starts empty in each clone).
set -euo pipefail
base="${1:?usage: benchmarks/main_command_ab.sh BASELINE_REV [WORKDIR]}"
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="${2:-$(mktemp -d)}"
declare -A total
for side in baseline head; do
  rev="$base"; [ "$side" = head ] && rev="$(git -C "$repo" rev-parse HEAD)"
  tree="$work/$side"
  rm -rf "$tree" && git clone -q "$repo" "$tree" && git -C "$tree" checkout -q "$rev"
  echo "== $side $(git -C "$tree" log --oneline -1 | cut -c1-60) ($(uptime | sed 's/.*load/load/'))"
  (cd "$tree" && python3 -m nox -s ex1 ex2 ex3 report --install-only > "$work/$side-setup.log" 2>&1)
  t=0
  for s in ex1 ex2 ex3 report; do
    (cd "$tree" && /usr/bin/time -f "%e %U" -o "$work/time" python3 -m nox -s "$s" > "$work/$side-$s.log" 2>&1) \
      || echo "   $s FAILED (see $work/$side-$s.log)"
    read -r wall user < "$work/time"
    printf "   %-7s wall %7.1f s   user %7.1f s\n" "$s" "$wall" "$user"
    t=$(python3 -c "print($t + $wall)")
  done
  total[$side]=$t
  printf "   total   wall %7.1f s\n" "$t"
done
python3 -c "print(f'head / baseline: {${total[head]} / ${total[baseline]}:.2f}')"
