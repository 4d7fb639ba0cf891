#!/usr/bin/env bash
# tests/net/slurm.sh: a real SLURM on loopback (munged, slurmctld, slurmd
# from Debian's slurm-wlm) comes up inside $RTP_TMP, runs
# `srun -N1 -n4 hostname`, and goes down leaving no daemon or file behind.
set -u
here=$(cd "$(dirname "$0")" && pwd)
source "$here/harness.sh"
h_need_root "the SLURM harness" || exit 0
h_need_cmd slurmctld slurm-wlm munge && h_need_cmd munged munge || exit 1
h_init slurm
dir=$H_DIR

check "munged answers on its own socket" h_munge_start
check "slurmctld and slurmd up, node localhost idle" h_slurm_start 8
out=$(timeout 60 srun -N1 -n4 hostname 2>"$H_DIR/srun.err")
n=$(printf '%s\n' "$out" | grep -c "^$(hostname)\$")
check "srun -N1 -n4 hostname runs 4 tasks ($n)" test "$n" -eq 4
printf '#!/bin/sh\necho "task=$1 proc=$SLURM_PROCID local=$SLURM_LOCALID"\n' >"$H_DIR/task.sh"
chmod +x "$H_DIR/task.sh"
printf '0-3 %s %%t\n' "$H_DIR/task.sh" >"$H_DIR/mp.conf"
ids=$(timeout 60 srun -N1 -n4 --multi-prog "$H_DIR/mp.conf" 2>"$H_DIR/srun.err" | sort | tr '\n' ' ')
check "srun --multi-prog gives ranks 0..3 with SLURM_LOCALID ($ids)" \
    test "$ids" = "task=0 proc=0 local=0 task=1 proc=1 local=1 task=2 proc=2 local=2 task=3 proc=3 local=3 "
cpus=$(sinfo -h -n localhost -o %c)
check "node declared with 8 CPUs through config_overrides ($cpus)" test "$cpus" = 8
pids=("${H_PIDS[@]}")
h_teardown
check "daemons stopped (${pids[*]})" h_gone "${pids[@]}"
left=$(h_leftovers "$dir")
check "nothing left running from $dir${left:+: $left}" test -z "$left"
check "work dir removed" test ! -e "$dir"
exit $((tap_failed > 0))
