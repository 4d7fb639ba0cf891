#!/usr/bin/env bash
# tests/pipeline/supervise-slurm.sh: supervision under `rtpara --launch
# slurm` (the test SLURM of tests/net/harness.sh): srun cannot restart one
# task, so the task script restarts its own stage — a raycaster SIGKILLed
# inside the step is started again after 0.5 s, says HELLO again, the orbit
# completes with every frame, and the job, the session folder and the
# segment are gone afterwards.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/../net/harness.sh"
h_need_root "the SLURM supervision test" || exit 0
h_need_cmd slurmctld slurm-wlm munge && h_need_cmd munged munge || exit 1
h_init supervise-slurm
uid=$(id -u)
h_snapshot_bin
check "launcher with slurm mode" h_launcher
h_e2e_volume
check "munged up" h_munge_start
check "slurmctld and slurmd up" h_slurm_start 8
export RTP_SHARED_DIR=$H_DIR/shared
N=1000
"$H_LAUNCHER" --launch slurm -p debug -r 2 -s 64x48x40 -i "$H_VOL" -w 128x128 \
    --ready-timeout 30000 -a --out "$H_DIR/o" --frames $N -v >"$H_DIR/run.log" 2>&1 &
lp=$!
H_PIDS+=("$lp")
h_wait 60 grep -q '^frame 15 ' "$H_DIR/run.log"
check "the orbit is running (frame 15)" grep -q '^frame 15 ' "$H_DIR/run.log"
# rank 1: the raycaster child of a task script of this run's session folder
vp=
for t in $(pgrep -f -- "$RTP_SHARED_DIR/slurm-run-$lp-.*/task.sh raycaster"); do
    for c in $(pgrep -P "$t"); do
        tr '\0' ' ' <"/proc/$c/cmdline" 2>/dev/null | grep -q -- '--rank 1 ' && vp=$c
    done
done
[ -n "$vp" ] && kill -KILL "$vp"
ok $? "raycaster rank 1 killed inside the step (pid ${vp:-none})"
wait "$lp"; st=$?
n=$(find "$H_DIR/o" -name 'frame-[0-9]*.png' | wc -l)
[ $st -eq 0 ] && [ "$n" -eq $N ]; ok $? "the run exits 0 ($st) with all $N frame files ($n)"
grep -q -E "^rtpara: raycaster rank 1 on [^ ]+ exited with status 137; restarting it in 0\.500 s$" "$H_DIR/run.log"
ok $? "the task's restart line: $(grep -m1 'restarting it' "$H_DIR/run.log")"
hellos=$(grep -c 'driver: HELLO from raycaster rank 1 pid' "$H_DIR/run.log")
[ "$hellos" -ge 2 ]; ok $? "rank 1 said HELLO again ($hellos HELLOs)"
last=$(tail -1 "$H_DIR/o/stats.tsv" | awk -F'\t' '{print $NF}')
[ "$last" = - ]; ok $? "the last frame is complete (missing '$last')"
check "the job is gone" h_wait 15 bash -c '[ -z "$(squeue -h)" ]'
check "the session folder is removed" h_wait 10 bash -c "[ -z \"\$(ls -A '$RTP_SHARED_DIR')\" ]"
check "no stage left" h_wait 10 bash -c "! pgrep -f -- '[s]lurm-run-$lp-' >/dev/null"
check "no segment left" h_wait 10 bash -c "[ \$(ls /dev/shm | grep -c '^rtpara-$uid-run-$lp-n') -eq 0 ]"
