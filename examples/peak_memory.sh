#!/usr/bin/env bash
# Peak resident memory of a command and all its child processes, summed.
#   examples/peak_memory.sh graspscan enumerate meshes/box.stl -n 200 --quiet
# Samples /proc every 0.2 s; prints the peak of the summed RSS in MiB at the end.
set -u
"$@" &
root=$!
peak=0
tree_rss() {
    local pids="$1" all="$1" children
    while [ -n "$pids" ]; do
        children=$(for p in $pids; do cat /proc/$p/task/*/children 2>/dev/null; done | tr '\n' ' ')
        all="$all $children"
        pids=$(echo $children)
    done
    for p in $all; do awk '/^VmRSS/ {print $2}' /proc/$p/status 2>/dev/null; done | awk '{s += $1} END {print s + 0}'
}
while kill -0 "$root" 2>/dev/null; do
    rss=$(tree_rss "$root")
    [ "$rss" -gt "$peak" ] && peak=$rss
    sleep 0.2
done
wait "$root"
status=$?
echo "peak resident memory (all processes): $((peak / 1024)) MiB" >&2
exit $status
