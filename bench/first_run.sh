#!/usr/bin/env bash
# The first runs after an install: each command from an empty numba cache (NUMBA_CACHE_DIR) and an
# empty pinbal cache (XDG_CACHE_HOME), in the order a new user meets them, then `pinbal warmup`
# from an empty cache and again. Prints each command's compile notice, verdict, wall and CPU time,
# and the load average. The compile times in pinbal/model/kernel_cache.py (SECONDS) come from
# warmup's per-group lines on an idle machine.
#   bash bench/first_run.sh [PINBAL]      (default: the pinbal on PATH)
set -u
PINBAL=${1:-pinbal}
cd "$(mktemp -d)"
export NUMBA_CACHE_DIR=$PWD/numba XDG_CACHE_HOME=$PWD/cache
run() {
  echo "--- pinbal ${*:2}"
  /usr/bin/time -f "wall %e s, cpu %U+%S s" "$@" 2>&1 | grep -E "^pinbal|^compiled|^wall|^[a-z_]+ \((ddp|lqr)\)|^FALLS" | cut -c1-200
  echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
}
run "$PINBAL" solve --body two_link --push 20
run "$PINBAL" solve --body two_link --push 20 --support contact
run "$PINBAL" solve --body four_link --push 10
run "$PINBAL" solve --body human --push 5
run "$PINBAL" solve --body human --push 5 --support contact
export NUMBA_CACHE_DIR=$PWD/numba-warmup
run "$PINBAL" warmup
run "$PINBAL" warmup
