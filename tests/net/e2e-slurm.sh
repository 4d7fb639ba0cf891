#!/usr/bin/env bash
# tests/net/e2e-slurm.sh: `rtpara --launch slurm -p debug` under the test
# SLURM (tests/net/harness.sh): one srun step of loader, compositor and 4
# raycasters (--multi-prog) gives the same image and depth as local mode in
# screen and object decomposition; the allocation, the session folder and
# the shared-memory segment are gone afterwards.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/harness.sh"
h_need_root "the SLURM end-to-end test" || exit 0
h_need_cmd slurmctld slurm-wlm munge && h_need_cmd munged munge || exit 1
h_init e2e-slurm
BIN=${RTP_BIN:?run through make check}
uid=$(id -u)
h_snapshot_bin
check "launcher with ssh and slurm modes" h_launcher
h_e2e_volume
vol=$H_VOL
check "munged up" h_munge_start
check "slurmctld and slurmd up" h_slurm_start 8
export RTP_SHARED_DIR=$H_DIR/shared

segments() { ls /dev/shm 2>/dev/null | grep -c "^rtpara-$uid-run-.*-n[0-9]*$"; }

h_e2e_run local-screen screen --run-dir "$H_DIR/run-local-s"
h_e2e_run local-object object --run-dir "$H_DIR/run-local-o"
segs0=$(segments)
h_e2e_run slurm-screen screen --launch slurm -p debug -v
h_e2e_run slurm-object object --launch slurm -p debug
h_e2e_same local-screen slurm-screen "slurm, 4 tiles = local"
h_e2e_same local-object slurm-object "slurm, 4 bricks = local"
check "one srun step: 6 tasks with --multi-prog" \
    grep -q "srun step of 6 tasks (--multi-prog): 1 loader(s), 1 compositor, 4 raycasters" "$H_DIR/slurm-screen.log"
steps=$(grep -c "launch task StepId=" "$H_DIR/slurm/log/slurmd-localhost.log")
check "slurmd launched one step per run ($steps)" test "$steps" -eq 2
check "the stages stopped cleanly (no step cancelled)" bash -c "! grep -q CANCELLED '$H_DIR/slurm-screen.log' '$H_DIR/slurm-object.log'"
check "the allocations were released" h_wait 10 bash -c '[ -z "$(squeue -h)" ]'
check "session folders removed from RTP_SHARED_DIR" bash -c "[ -z \"\$(ls -A '$RTP_SHARED_DIR')\" ]"
check "no shared-memory segment left" test "$(segments)" -eq "$segs0"

# inside an allocation --launch slurm is the default and uses it. CI saw
# this run exit 1 once, its step cancelled 0.5 s after it started, and
# never since in 15 runs here with both cores loaded: a failed first try
# prints its output (for the next one who sees it) and is tried once more.
in_alloc() {
    rm -rf "$H_DIR/o-alloc"
    out=$(timeout 120 salloc -N1 -n6 -p debug "$H_LAUNCHER" -v -r 4 -t screen -s 64x48x40 -i "$vol" \
        -w 128x128 -a --out "$H_DIR/o-alloc" --frames 2 --timeout-ms 30000 --deadline-ms 20000 2>&1)
}
in_alloc; st=$?
if [ $st -ne 0 ]; then
    echo "# the run inside salloc exited with $st; its output:"
    printf '%s\n' "$out" | tail -25 | cut -c1-240 | sed "s|^|#   |"
    h_wait 10 bash -c '[ -z "$(squeue -h)" ]'
    in_alloc; st=$?
fi
printf '%s\n' "$out" >"$H_DIR/alloc.log"
check "inside salloc the default launch is slurm (exit $st)" \
    bash -c "[ $st -eq 0 ] && grep -q 'srun step of 6 tasks' <<<\"\$1\"" _ "$out"
h_e2e_same local-screen alloc "slurm inside an allocation = local"
check "and no job is left" h_wait 10 bash -c '[ -z "$(squeue -h)" ]'

# --- the launcher SIGKILLed mid-run: the step, the allocation and the folder go
"$H_LAUNCHER" --launch slurm -p debug -r 4 -t screen -s 64x48x40 -i "$vol" \
    -w 128x128 -a --no-files --frames 100000 -v --timeout-ms 30000 >"$H_DIR/kill.log" 2>&1 &
lp=$!
H_PIDS+=("$lp")
h_wait 60 grep -q '^frame 3 ' "$H_DIR/kill.log"
check "SIGKILL: pipeline running before the signal" grep -q '^frame 3 ' "$H_DIR/kill.log"
kill -KILL $lp
wait $lp 2>/dev/null
check "SIGKILL: the job is gone within 15 s" h_wait 15 bash -c '[ -z "$(squeue -h)" ]'
check "SIGKILL: the session folder is removed" \
    h_wait 10 bash -c "[ -z \"\$(ls -A '$RTP_SHARED_DIR')\" ]"
check "SIGKILL: no stage left" h_wait 10 bash -c "! pgrep -f -- '[s]lurm-run-$lp-' >/dev/null"
check "SIGKILL: no segment left" h_wait 10 bash -c "[ \$(ls /dev/shm | grep -c '^rtpara-$uid-run-$lp-n') -eq 0 ]"

# --- two nodes: network namespaces with a slurmd each ----------------------
h_teardown_slurm() { # stop this cluster's daemons, keep the rest
    local p
    SLURM_CONF=$H_SLURM_CONF scancel -u "$(id -un)" 2>/dev/null
    for p in "${H_PID_slurmd:-}" "${H_PID_slurmctld:-}"; do [ -n "$p" ] && h_stop_pid "$p"; done
}
h_teardown_slurm
if h_netns_switch && h_netns_host 1 && a1=$H_NS_ADDR && n1=$H_NS &&
    h_netns_host 2 && a2=$H_NS_ADDR && n2=$H_NS &&
    mv "$H_DIR/slurm" "$H_DIR/slurm-1node" && h_slurm_start 4 "node1=$a1@$n1" "node2=$a2@$n2"; then
    pass "a 2-node SLURM: slurmd in namespaces $a1 and $a2"
    got=$(timeout 60 srun -N2 -n2 bash -c 'echo $SLURMD_NODENAME=$(ip -o -4 addr show dev eth0 | awk "{print \$4}")' 2>&1 | sort | tr '\n' ' ')
    check "each node runs its tasks in its own namespace ($got)" test "$got" = "node1=$a1/24 node2=$a2/24 "
    RTP_SLURM_NODES=2 h_e2e_run slurm2-screen screen --launch slurm -p debug -v
    RTP_SLURM_NODES=2 h_e2e_run slurm2-object object --launch slurm -p debug
    h_e2e_same local-screen slurm2-screen "slurm, 2 nodes, 4 tiles = local"
    h_e2e_same local-object slurm2-object "slurm, 2 nodes, 4 bricks = local"
    check "one srun step: 2 loaders, 1 compositor, 4 raycasters" \
        grep -q "srun step of 7 tasks (--multi-prog): 2 loader(s), 1 compositor, 4 raycasters" "$H_DIR/slurm2-screen.log"
    check "the viewer reached node1 at its NodeAddr" grep -q "from node1 ($a1)" "$H_DIR/slurm2-screen.log"
    for nd in node1 node2; do
        c=$(grep -c "launch task StepId=" "$H_DIR/slurm/log/slurmd-$nd.log")
        check "$nd ran the probe step and both runs ($c)" test "$c" -eq 3
    done
    check "the allocations were released" h_wait 10 bash -c '[ -z "$(squeue -h)" ]'
    check "no shared-memory segment left" test "$(segments)" -eq "$segs0"
else
    fail "a 2-node SLURM in namespaces"
fi

h_e2e_finish
