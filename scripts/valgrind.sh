#!/usr/bin/env bash
# Runs a short rollout (several episodes in one env, so worlds are filled and emptied) under
# valgrind's memcheck and fails on any memory error or any definite/indirect leak.
#   bash scripts/valgrind.sh [extra cargo flags, e.g. --features gym-exact]
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || { echo "valgrind.sh: valgrind missing (bash scripts/setup)" >&2; exit 1; }
cargo build --quiet --bin walker "$@"
bin=$(cargo build --quiet --bin walker "$@" --message-format=json \
  | grep -o '"executable":"[^"]*walker"' | head -n 1 | cut -d'"' -f4)
[ -x "$bin" ] || { echo "valgrind.sh: could not find the walker binary" >&2; exit 1; }
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
valgrind --quiet --leak-check=full --show-leak-kinds=definite,indirect \
  --errors-for-leak-kinds=definite,indirect --error-exitcode=3 --log-file="$log" \
  "$bin" rollout --seed 5 --hardcore --policy random --episodes 4 --steps 60 >/dev/null || status=$?
cat "$log"
if [ "$status" -ne 0 ]; then
  echo "valgrind.sh: memcheck reported errors or leaks (exit $status)" >&2
  exit 1
fi
echo "valgrind.sh: no memory errors, no leaks"
