#!/usr/bin/env bash
# Peak resident memory of a command and all its child processes, summed.
#   examples/peak_memory.sh graspscan enumerate meshes/box.stl -n 200 --quiet
#   timeout -s INT 30 examples/peak_memory.sh graspscan enumerate meshes/box.stl -n 3000 --yes
# Samples /proc every 0.2 s; prints the peak of the summed RSS in MiB at the end
# and exits with the command's status.
#
# Signals reach the command: Ctrl-C, SIGTERM or SIGHUP sent to this script is
# passed on to the command's process group (the command and the workers it
# forked), and the script waits for the command to stop before it reports.
# (A plain `cmd &` in a script would not do: the command would start with
# SIGINT ignored, and killing the script would leave it running.)
set -u
set -m           # job control for this one job: the command gets its own process group, SIGINT not ignored
"$@" &
root=$!
set +m           # the rest (sleep, cat) runs in the script's group
forward() {
    kill -s "$1" -- "-$root" 2>/dev/null || kill -s "$1" "$root" 2>/dev/null
}
trap 'forward INT' INT
trap 'forward TERM' TERM
trap 'forward HUP' HUP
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
    [ "${rss:-0}" -gt "$peak" ] && peak=$rss   # empty if a signal cut the sample short
    sleep 0.2 &                                # a trapped signal ends `wait` at once
    wait $! 2>/dev/null
done
# A trapped signal interrupts `wait` (status > 128) before the command has
# stopped; wait again until it really has, so its own status is the one reported.
status=0
while :; do
    wait "$root"
    status=$?
    kill -0 "$root" 2>/dev/null || break
done
echo "peak resident memory (all processes): $((peak / 1024)) MiB" >&2
exit $status
