# scripts/lib/remote.sh: the launcher's ssh and SLURM modes. Sourced by
# scripts/rtpara; puts the stages on other hosts over tcp:// with CURVE
# keys made per session, and cleans up what it started there. docs/CLUSTER.md.
# shellcheck shell=bash
# The launcher's variables (nrc, input, ...) are set by scripts/rtpara and
# RTP_REMOTE_* are read there:
# shellcheck disable=SC2154,SC2034
#
# The launcher calls, in this order:
#   rtp_remote_init ssh HOST[,HOST...]  |  rtp_remote_init slurm
#       checks the hosts / SLURM, makes the session's CURVE keys, picks the
#       endpoints; sets RTP_REMOTE_VIEWER_ARGS (the driver's --pub
#       --frame-ep --ctl --loader flags) and exports RTP_CURVE_DIR and
#       RTP_CURVE_CLIENT for the viewer it starts itself.
#   start viewer "$viewer" "${RTP_REMOTE_VIEWER_ARGS[@]}" ...
#   rtp_remote_start      starts loaders, compositor and raycasters through
#                         the launcher's `start NAME PROG ARGS...`
#   rtp_remote_cleanup    after the launcher stopped its processes: stops
#                         what is left on the hosts, removes the session dirs
# It reads the launcher's variables nrc decomp sizes quant loader_extra input loader
# compositor raycaster session run_dir verbose prog, and these environment
# variables:
#   RTP_SSH_OPTS      extra ssh options, split on blanks (e.g. "-F FILE")
#   RTP_REMOTE_BIN    directory of the rtp-* programs on the hosts
#                     (default: the same paths as here)
#   RTP_REMOTE_LOADERS  ssh mode: "all" (default: a loader per host) or
#                     "first" (only the first host; the others' raycasters
#                     get inline bricks over tcp)
#   RTP_VIEWER_ADDR   this host's address as the others reach it (default:
#                     the source address of the route to the first host /
#                     node)
#   RTP_SLURM_PARTITION, RTP_SLURM_NODES, RTP_SLURM_OPTS  slurm mode: -p,
#                     -N (default: the allocation's nodes, else 1), extra
#                     srun options. Outside an allocation it takes one
#                     (salloc --no-shell) and cancels it at the end.
#   RTP_SHARED_DIR    slurm mode: a directory every node sees (default
#                     $HOME/.rtpara); the session's keys and task script go
#                     in a fresh 0700 folder there

RTP_REMOTE_MODE=
RTP_REMOTE_HOSTS=()
RTP_REMOTE_ADDRS=()
RTP_REMOTE_DIRS=()
RTP_REMOTE_VIEWER_ARGS=()
RTP_REMOTE_SHARED=

rtp_remote_die() { echo "${prog:-rtpara}: $*" >&2; exit 2; }
rtp_remote_say() { [ "${verbose:-0}" -eq 1 ] && echo "${prog:-rtpara}: $*" >&2; return 0; }

# A tcp port that nothing on this host listens on now (a guess for the
# others; the bind there fails loudly if it is taken), below the kernel's
# ephemeral range: a port from inside it can become the source port of any
# outgoing connection (ssh, a stage's connect) between this pick and the
# stage's bind, which then fails.
rtp_remote_port() {
    local p i lo=32768
    read -r lo _ 2>/dev/null </proc/sys/net/ipv4/ip_local_port_range || lo=32768
    [ "${lo:-0}" -gt 12000 ] 2>/dev/null || lo=32768
    for ((i = 0; i < 100; i++)); do
        p=$((10000 + (RANDOM * 32768 + RANDOM) % (lo - 10000)))
        case " ${RTP_REMOTE_USED_PORTS:-} " in *" $p "*) continue ;; esac
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
            RTP_REMOTE_USED_PORTS="${RTP_REMOTE_USED_PORTS:-} $p"
            echo "$p"
            return 0
        fi
    done
    return 1
}

# First IPv4 address of a host name (or the name itself if it is one).
rtp_remote_resolve() {
    local h=$1 a
    if [[ $h =~ ^[0-9]+\.[0-9]+\.[0-9]+\.[0-9]+$ ]]; then echo "$h"; return 0; fi
    a=$(getent ahostsv4 "$h" 2>/dev/null | awk 'NR == 1 { print $1 }')
    [ -n "$a" ] && echo "$a"
}

# The address of this host on the route to $1.
rtp_remote_src_addr() {
    ip -o -4 route get "$1" 2>/dev/null | sed -n 's/.* src \([0-9.]*\).*/\1/p' | head -1
}

rtp_remote_ssh() { # host command-string
    local h=$1; shift
    # shellcheck disable=SC2086
    ssh ${RTP_SSH_OPTS:-} -o BatchMode=yes "$h" "$@"
}

# One word quoted for a POSIX shell on the other side.
rtp_remote_q() { printf "'%s'" "${1//\'/\'\\\'\'}"; }

rtp_remote_prog() { # local program path -> path on the hosts
    if [ -n "${RTP_REMOTE_BIN:-}" ]; then echo "$RTP_REMOTE_BIN/${1##*/}"; else echo "$1"; fi
}

rtp_remote_keys() { # dir peers
    local kg
    kg=$(rtp_remote_prog "${bindir:-}/rtp-keygen")
    [ -x "${bindir:-}/rtp-keygen" ] && kg=$bindir/rtp-keygen
    [ -x "$kg" ] || kg=$(command -v rtp-keygen) ||
        rtp_remote_die "rtp-keygen not found (in ${bindir:-?} or PATH): needed for CURVE keys"
    "$kg" --dir "$1" --peers "$2" >/dev/null || rtp_remote_die "$1: cannot make the session keys"
}

# ---- ssh -----------------------------------------------------------------

rtp_remote_init_ssh() {
    local list=$1 h a i
    [ -n "$list" ] || rtp_remote_die "--launch ssh needs --hosts h1,h2,..."
    IFS=, read -r -a RTP_REMOTE_HOSTS <<<"$list"
    [ ${#RTP_REMOTE_HOSTS[@]} -ge 1 ] || rtp_remote_die "--hosts '$list': no host"
    for h in "${RTP_REMOTE_HOSTS[@]}"; do
        [[ $h =~ ^[A-Za-z0-9._@:-]+$ ]] || rtp_remote_die "--hosts: '$h' is not a host name"
        a=$(rtp_remote_resolve "${h#*@}") ||
            rtp_remote_die "--hosts: '$h': cannot resolve it to an IPv4 address"
        [ -n "$a" ] || rtp_remote_die "--hosts: '$h': cannot resolve it to an IPv4 address"
        RTP_REMOTE_ADDRS+=("$a")
    done
    local vaddr=${RTP_VIEWER_ADDR:-$(rtp_remote_src_addr "${RTP_REMOTE_ADDRS[0]}")}
    [ -n "$vaddr" ] || rtp_remote_die "cannot tell this host's address as ${RTP_REMOTE_HOSTS[0]} sees it; set RTP_VIEWER_ADDR"
    local nh=${#RTP_REMOTE_HOSTS[@]}
    rtp_remote_keys "$run_dir/keys" $((2 + nh + nrc))
    rtp_remote_wrapper >"$run_dir/keys/run.sh"
    chmod 600 "$run_dir/keys/run.sh"
    export RTP_CURVE_DIR=$run_dir/keys RTP_CURVE_CLIENT=0
    for ((i = 0; i < nh; i++)); do
        h=${RTP_REMOTE_HOSTS[i]}
        local d
        # the keys keep their modes (tar), so secrets stay 0600;
        # the session dir there: fresh (mktemp), under /tmp/rtpara-UID only
        # when lstat shows our own 0700 directory (a planted link or another
        # user's directory is left alone: a fresh parent of its own instead)
        d=$(tar -C "$run_dir" -cf - keys | rtp_remote_ssh "$h" \
            'umask 077; u=$(id -u); b=/tmp/rtpara-$u; mkdir -m 700 "$b" 2>/dev/null; [ "$(stat -c %F:%u:%a -- "$b" 2>/dev/null)" = "directory:$u:700" ] || b=$(mktemp -d "/tmp/rtpara-$u.XXXXXX") && d=$(mktemp -d "$b/ssh-XXXXXX") && tar -C "$d" -xf - && chmod 700 "$d/keys" && echo "$d"') ||
            rtp_remote_die "ssh $h: cannot reach it or make the session directory (BatchMode ssh must work: ssh $h true)"
        [ -n "$d" ] || rtp_remote_die "ssh $h: no session directory made"
        RTP_REMOTE_DIRS+=("$d")
        rtp_remote_say "host $h ($(rtp_remote_ssh "$h" hostname 2>/dev/null)): session dir $d"
    done
    RTP_R_VADDR=$vaddr
    RTP_R_PUB=tcp://$vaddr:$(rtp_remote_port)
    RTP_R_FRAMES=tcp://$vaddr:$(rtp_remote_port)
    RTP_R_CTL=tcp://$vaddr:$(rtp_remote_port)
    RTP_R_LOADER_PORTS=()
    for ((i = 0; i < nh; i++)); do RTP_R_LOADER_PORTS+=("$(rtp_remote_port)"); done
    RTP_R_COMP=tcp://${RTP_REMOTE_ADDRS[0]}:$(rtp_remote_port)
    RTP_REMOTE_VIEWER_ARGS=(--pub "$RTP_R_PUB" --frame-ep "$RTP_R_FRAMES" --ctl "$RTP_R_CTL"
        --loader "tcp://${RTP_REMOTE_ADDRS[0]}:${RTP_R_LOADER_PORTS[0]}")
}

# rtp_remote_ssh_start NAME HOSTINDEX CLIENT PROG ARGS...: runs PROG on the
# host through ssh, with the session's keys; the launcher tracks the local
# ssh process. On the host a small shell waits for PROG, records its pid,
# and stops it when the ssh connection goes away (its parent changes).
rtp_remote_ssh_start() {
    local name=$1 i=$2 client=$3; shift 3
    local d=${RTP_REMOTE_DIRS[i]} h=${RTP_REMOTE_HOSTS[i]} w cmd
    cmd="cd / && RTP_CURVE_DIR=$(rtp_remote_q "$d/keys") RTP_CURVE_CLIENT=$client"
    [ -n "${GLIBC_TUNABLES:-}" ] && cmd+=" GLIBC_TUNABLES=$(rtp_remote_q "$GLIBC_TUNABLES")"
    cmd+=" exec sh $(rtp_remote_q "$d/keys/run.sh") ${name//[^A-Za-z0-9]/_}"
    for w in "$@"; do cmd+=" $(rtp_remote_q "$w")"; done
    # shellcheck disable=SC2086
    start "$name on $h" ssh ${RTP_SSH_OPTS:-} -o BatchMode=yes -T "$h" "$cmd"
}

# The wrapper run.sh NAME PROG ARGS... that the hosts run: starts PROG,
# records its pid in the session dir, forwards TERM, stops PROG when the
# ssh connection goes away (the wrapper's parent changes), and exits with
# PROG's status, so the launcher sees the stage die and restarts it.
rtp_remote_wrapper() {
    cat <<'EOF'
# rtpara ssh-mode wrapper (scripts/lib/remote.sh)
d=${0%/keys/run.sh}
name=$1; shift
"$@" &
p=$!
echo $p >"$d/$name.pid"
trap 'kill -TERM $p 2>/dev/null' TERM HUP INT
pp=$(cut -d" " -f4 /proc/$$/stat)
while kill -0 $p 2>/dev/null; do
    [ "$(cut -d" " -f4 /proc/$$/stat)" = "$pp" ] || { kill -TERM $p 2>/dev/null; break; }
    sleep 0.2
done
wait $p
st=$?
rm -f "$d/$name.pid"
# a stage that died by itself leaves the dir to the launcher, which may
# start it again; when the launcher is gone (the connection lost), the
# last stage of this host out removes the session dir
if [ "$(cut -d" " -f4 /proc/$$/stat)" != "$pp" ] && ! ls "$d"/*.pid >/dev/null 2>&1; then
    rm -rf "$d"
    case ${d%/*} in /tmp/rtpara-*.*) rmdir "${d%/*}" 2>/dev/null ;; esac
fi
exit $st
EOF
}

rtp_remote_start_ssh() {
    local nh=${#RTP_REMOTE_HOSTS[@]} i r in nl=${#RTP_REMOTE_HOSTS[@]}
    in=$(realpath "$input")
    case ${RTP_REMOTE_LOADERS:-all} in
    all) ;;
    first) nl=1 ;;
    *) rtp_remote_die "RTP_REMOTE_LOADERS=$RTP_REMOTE_LOADERS: want all or first" ;;
    esac
    for ((i = 0; i < nl; i++)); do
        rtp_remote_ssh_start "loader" "$i" $((1 + i)) "$(rtp_remote_prog "$loader")" \
            -q "$quant" -s "$sizes" --session "$session-h$i" "${loader_extra[@]+"${loader_extra[@]}"}" \
            --bind "tcp://${RTP_REMOTE_ADDRS[i]}:${RTP_R_LOADER_PORTS[i]}" \
            --ctl "$RTP_R_CTL" "$in"
    done
    rtp_remote_ssh_start "compositor" 0 $((1 + nh)) "$(rtp_remote_prog "$compositor")" \
        --framereq "$RTP_R_PUB" --bind "$RTP_R_COMP" --frame "$RTP_R_FRAMES" --ctl "$RTP_R_CTL" \
        "${comp_extra[@]+"${comp_extra[@]}"}"
    for ((r = 0; r < nrc; r++)); do
        i=$((r % nh))
        # the loader of its own host: bricks by shared memory; a host
        # without a loader gets inline bricks from host 0's over tcp
        local l=$i shm=()
        [ "$i" -ge "$nl" ] && l=0 shm=(--no-shm)
        rtp_remote_ssh_start "raycaster rank $r" "$i" $((2 + nh + r)) \
            "$(rtp_remote_prog "$raycaster")" --rank "$r" \
            --loader "tcp://${RTP_REMOTE_ADDRS[l]}:${RTP_R_LOADER_PORTS[l]}" "${shm[@]}" \
            --framereq "$RTP_R_PUB" --framelet "$RTP_R_COMP" --ctl "$RTP_R_CTL" \
            "${rc_extra[@]+"${rc_extra[@]}"}"
    done
}

rtp_remote_cleanup_ssh() {
    local i d
    for i in "${!RTP_REMOTE_DIRS[@]}"; do
        d=${RTP_REMOTE_DIRS[i]}
        # shellcheck disable=SC2016
        rtp_remote_ssh "${RTP_REMOTE_HOSTS[i]}" "d=$(rtp_remote_q "$d"); s=$(rtp_remote_q "$session-h$i")"'
case $d in /tmp/rtpara-*/ssh-*) ;; *) exit 1 ;; esac
for f in "$d"/*.pid; do [ -f "$f" ] && kill -TERM "$(cat "$f")" 2>/dev/null; done
n=0
while [ $n -lt 30 ]; do
  alive=0
  for f in "$d"/*.pid; do [ -f "$f" ] && kill -0 "$(cat "$f")" 2>/dev/null && alive=1; done
  [ $alive = 0 ] && break
  sleep 0.1; n=$((n + 1))
done
for f in "$d"/*.pid; do [ -f "$f" ] && kill -KILL "$(cat "$f")" 2>/dev/null; done
rm -f "/dev/shm/rtpara-$(id -u)-$s"
rm -rf "$d"
case ${d%/*} in /tmp/rtpara-*.*) rmdir "${d%/*}" 2>/dev/null ;; esac' </dev/null >/dev/null 2>&1 ||
            echo "${prog:-rtpara}: ${RTP_REMOTE_HOSTS[i]}: could not clean $d" >&2
    done
    RTP_REMOTE_DIRS=()
}

# ---- slurm ---------------------------------------------------------------

rtp_remote_init_slurm() {
    command -v srun >/dev/null || rtp_remote_die "--launch slurm: srun not found (install slurm-client or load its module)"
    local nodes=${RTP_SLURM_NODES:-${SLURM_JOB_NUM_NODES:-1}}
    [[ $nodes =~ ^[0-9]+$ ]] && [ "$nodes" -ge 1 ] || rtp_remote_die "--launch slurm: RTP_SLURM_NODES=$nodes: want a node count >= 1"
    RTP_R_NODES=$nodes
    local nodelist=${SLURM_JOB_NODELIST:-}
    RTP_R_JOBID=${SLURM_JOB_ID:-}
    RTP_R_OWNJOB=
    if [ -z "$RTP_R_JOBID" ]; then
        # outside an allocation: take one (the viewer stays here)
        local opts=(--no-shell --job-name rtpara -N "$nodes" -n $((nodes + 1 + nrc)))
        [ -n "${RTP_SLURM_PARTITION:-}" ] && opts+=(-p "$RTP_SLURM_PARTITION")
        rtp_remote_say "salloc ${opts[*]}"
        local out
        # salloc's own lines ("Pending job allocation ...") go to the user,
        # through our stderr itself: tee /dev/stderr would open the file
        # anew at offset 0 and overwrite a log that stderr is redirected to
        out=$(set -o pipefail; salloc "${opts[@]}" 2>&1 |
            while IFS= read -r l || [ -n "$l" ]; do printf '%s\n' "$l"; printf '%s\n' "$l" >&2; done) ||
            rtp_remote_die "--launch slurm: salloc ${opts[*]} failed: $(echo "$out" | tail -1)"
        RTP_R_JOBID=$(echo "$out" | sed -n 's/.*Granted job allocation \([0-9]*\).*/\1/p' | head -1)
        [ -n "$RTP_R_JOBID" ] || rtp_remote_die "--launch slurm: salloc: no job id in '$out'"
        RTP_R_OWNJOB=$RTP_R_JOBID
        nodelist=$(squeue -h -j "$RTP_R_JOBID" -o %N 2>/dev/null)
    fi
    local node0
    node0=$(scontrol show hostnames "$nodelist" 2>/dev/null | head -1)
    [ -n "$node0" ] || rtp_remote_die "--launch slurm: job $RTP_R_JOBID: cannot tell its nodes (nodelist '$nodelist')"
    # SLURM's own address of the node (NodeAddr), else its name resolved
    local addr0
    addr0=$(scontrol show node "$node0" -o 2>/dev/null | sed -n 's/.* NodeAddr=\([^ ]*\).*/\1/p')
    RTP_R_NODE0=$(rtp_remote_resolve "${addr0:-$node0}") ||
        rtp_remote_die "--launch slurm: node $node0: cannot resolve it to an IPv4 address"
    [ -n "$RTP_R_NODE0" ] || rtp_remote_die "--launch slurm: node $node0: cannot resolve it to an IPv4 address"
    # the session folder every node sees (made once there is an allocation)
    local base=${RTP_SHARED_DIR:-$HOME/.rtpara}
    mkdir -p -m 700 "$base" || rtp_remote_die "--launch slurm: $base: cannot create (RTP_SHARED_DIR)"
    [ -O "$base" ] || rtp_remote_die "--launch slurm: $base: not owned by you"
    RTP_REMOTE_SHARED=$(mktemp -d "$base/slurm-$session-XXXXXX") ||
        rtp_remote_die "--launch slurm: $base: cannot make the session folder"
    chmod 700 "$RTP_REMOTE_SHARED"
    rtp_remote_keys "$RTP_REMOTE_SHARED/keys" $((2 + nodes + nrc))
    # the viewer is the last client key: task ids of the step come first
    export RTP_CURVE_DIR=$RTP_REMOTE_SHARED/keys RTP_CURVE_CLIENT=$((1 + nodes + nrc))
    local vaddr=${RTP_VIEWER_ADDR:-}
    [ -n "$vaddr" ] || vaddr=$(rtp_remote_src_addr "$RTP_R_NODE0")
    [ -n "$vaddr" ] || rtp_remote_die "--launch slurm: cannot tell this host's address as $node0 sees it; set RTP_VIEWER_ADDR"
    RTP_R_VADDR=$vaddr
    local ppub pfr pctl
    ppub=$(rtp_remote_port); pfr=$(rtp_remote_port); pctl=$(rtp_remote_port)
    RTP_R_PL=$(rtp_remote_port)
    RTP_R_PC=$(rtp_remote_port)
    RTP_R_PUB=tcp://$vaddr:$ppub
    RTP_R_FRAMES=tcp://$vaddr:$pfr
    RTP_R_CTL=tcp://$vaddr:$pctl
    RTP_REMOTE_VIEWER_ARGS=(--pub "$RTP_R_PUB" --frame-ep "$RTP_R_FRAMES"
        --ctl "$RTP_R_CTL" --loader "tcp://$RTP_R_NODE0:$RTP_R_PL")
    rtp_remote_say "slurm job $RTP_R_JOBID, $nodes node(s) from $node0 ($RTP_R_NODE0); viewer at $vaddr"
}

# The task script's supervisor, `sup NAME PROG ARGS...`: srun cannot start
# one task of a running step again, so each task restarts its own stage
# where it runs, with the launcher's policy (0.5 s backoff doubling to 8 s,
# 0.5 s again after 10 s up;
# after 5 deaths in 60 s it gives up and exits 0, so that -K1 keeps the
# rest of the step; status 2, bad flags or input, ends the task at once).
rtp_remote_slurm_sup() {
    cat <<'EOF'
sup() {
    name=$1; shift
    p= stop=0 b=0 deaths= n=0
    trap 'stop=1; [ -n "$p" ] && kill -INT "$p" 2>/dev/null' INT TERM HUP
    while :; do
        t0=$(date +%s)
        "$@" &
        p=$!
        wait "$p"; st=$?
        while kill -0 "$p" 2>/dev/null; do wait "$p"; st=$?; done
        p=
        [ "$stop" = 1 ] || [ "$restart" = 0 ] || [ "$st" = 0 ] || [ "$st" = 2 ] && exit "$st"
        now=$(date +%s) kept=
        for d in $deaths $now; do [ $((now - d)) -lt 60 ] && kept="$kept $d"; done
        deaths=$kept
        n=$(echo $deaths | wc -w)
        if [ "$n" -ge 5 ]; then
            echo "rtpara: $name on $(hostname) exited with status $st, its ${n}th death in 60 s; not restarting it again (the rest keeps running)" >&2
            exit 0
        fi
        b=$((b * 2)); [ "$b" = 0 ] || [ $((now - t0)) -ge 10 ] && b=500; [ "$b" -gt 8000 ] && b=8000
        echo "rtpara: $name on $(hostname) exited with status $st; restarting it in $((b / 1000)).$(printf %03d $((b % 1000))) s" >&2
        sleep "$((b / 1000)).$(printf %03d $((b % 1000)))" &
        p=$!; wait "$p"; p=
        [ "$stop" = 1 ] && exit "$st"
    done
}
EOF
}

# Writes the step's task script and --multi-prog file. Task ids: 0..N-1
# loaders (one per node: cyclic distribution), N the compositor (node 0),
# N+1.. raycaster ranks 0.. spread over the nodes; each raycaster reads
# bricks from its own node's loader through shared memory.
rtp_remote_slurm_files() {
    local s=$RTP_REMOTE_SHARED n=$RTP_R_NODES in
    in=$(realpath "$input")
    {
        echo '#!/bin/sh'
        echo '# rtpara SLURM task (generated by scripts/lib/remote.sh)'
        echo "RTP_CURVE_DIR=$(rtp_remote_q "$s/keys"); export RTP_CURVE_DIR"
        echo 'RTP_CURVE_CLIENT=$SLURM_PROCID; export RTP_CURVE_CLIENT'
        echo "node0=$RTP_R_NODE0"
        echo "ctl=$(rtp_remote_q "$RTP_R_CTL"); pub=$(rtp_remote_q "$RTP_R_PUB"); frames=$(rtp_remote_q "$RTP_R_FRAMES")"
        echo "restart=${restart:-1}"
        rtp_remote_slurm_sup
        local ce="" re="" le="" w
        for w in "${comp_extra[@]+"${comp_extra[@]}"}"; do ce+=" $(rtp_remote_q "$w")"; done
        for w in "${rc_extra[@]+"${rc_extra[@]}"}"; do re+=" $(rtp_remote_q "$w")"; done
        for w in "${loader_extra[@]+"${loader_extra[@]}"}"; do le+=" $(rtp_remote_q "$w")"; done
        echo 'case $1 in'
        echo "loader) sup loader $(rtp_remote_q "$(rtp_remote_prog "$loader")") -q $(rtp_remote_q "$quant") -s $(rtp_remote_q "$sizes")$le --session $(rtp_remote_q "$session")-n\$SLURM_NODEID --bind 'tcp://*:$RTP_R_PL' --ctl \"\$ctl\" $(rtp_remote_q "$in") ;;"
        echo "compositor) sup compositor $(rtp_remote_q "$(rtp_remote_prog "$compositor")") --framereq \"\$pub\" --bind 'tcp://*:$RTP_R_PC' --frame \"\$frames\" --ctl \"\$ctl\"$ce ;;"
        echo "raycaster) r=\$((SLURM_PROCID - $((n + 1)))); sup \"raycaster rank \$r\" $(rtp_remote_q "$(rtp_remote_prog "$raycaster")") --rank \$r --loader 'tcp://127.0.0.1:$RTP_R_PL' --framereq \"\$pub\" --framelet \"tcp://\$node0:$RTP_R_PC\" --ctl \"\$ctl\"$re ;;"
        echo 'esac'
        echo 'echo "rtpara task: unknown role $1" >&2; exit 2'
    } >"$s/task.sh"
    chmod 700 "$s/task.sh"
    {
        echo "0-$((n - 1)) $s/task.sh loader"
        echo "$n $s/task.sh compositor"
        echo "$((n + 1))-$((n + nrc)) $s/task.sh raycaster"
    } >"$s/multi-prog.conf"
}

rtp_remote_start_slurm() {
    rtp_remote_slurm_files
    local n=$RTP_R_NODES opts=() w
    [ -n "${RTP_SLURM_PARTITION:-}" ] && [ -z "$RTP_R_OWNJOB" ] && opts+=(-p "$RTP_SLURM_PARTITION")
    opts+=(--jobid "$RTP_R_JOBID" -J "rtpara-$session")
    # shellcheck disable=SC2206
    [ -n "${RTP_SLURM_OPTS:-}" ] && opts+=(${RTP_SLURM_OPTS})
    # -K: one failing task ends the step (and the launcher sees srun exit).
    # srun and scancel take TERM as "cancel the step"; srun.sh turns the
    # launcher's TERM into scancel -s INT of the step, which the stages
    # take as "stop cleanly" (BYE, shared memory removed).
    local cmd="srun"
    for w in "${opts[@]}" -K1 -N "$n" -n $((n + 1 + nrc)) --distribution=cyclic \
        --multi-prog "$RTP_REMOTE_SHARED/multi-prog.conf"; do
        cmd+=" $(rtp_remote_q "$w")"
    done
    cat >"$RTP_REMOTE_SHARED/srun.sh" <<EOF
# rtpara SLURM step (generated by scripts/lib/remote.sh)
setpriv --pdeathsig KILL -- $cmd &
s=\$!
stop() {
    step=\$(squeue -h -s -j $(rtp_remote_q "$RTP_R_JOBID") -o '%i %j' 2>/dev/null | awk '\$2 == "rtpara-$session" { print \$1; exit }')
    if [ -n "\$step" ]; then scancel -s INT "\$step"; else kill -TERM \$s; fi
}
trap stop TERM INT HUP
wait \$s
st=\$?
kill -0 \$s 2>/dev/null && { wait \$s; st=\$?; }
# an allocation of our own ends with the step, even if the launcher was killed
[ -n $(rtp_remote_q "$RTP_R_OWNJOB") ] && scancel $(rtp_remote_q "$RTP_R_OWNJOB") 2>/dev/null
rm -rf $(rtp_remote_q "$RTP_REMOTE_SHARED")
exit \$st
EOF
    rtp_remote_say "srun step of $((n + 1 + nrc)) tasks (--multi-prog): $n loader(s), 1 compositor, $nrc raycasters"
    start "srun step" bash "$RTP_REMOTE_SHARED/srun.sh"
}

rtp_remote_cleanup_slurm() {
    if [ -n "${RTP_R_OWNJOB:-}" ]; then
        scancel "$RTP_R_OWNJOB" 2>/dev/null
        RTP_R_OWNJOB=
    fi
    [ -n "$RTP_REMOTE_SHARED" ] || return 0
    case $RTP_REMOTE_SHARED in */slurm-*) rm -rf "$RTP_REMOTE_SHARED" ;; esac
    RTP_REMOTE_SHARED=
}

# ---- the launcher's entry points -------------------------------------------

rtp_remote_init() { # ssh HOSTS | slurm
    RTP_REMOTE_MODE=$1
    case $1 in
    ssh) rtp_remote_init_ssh "${2:-}" ;;
    slurm) rtp_remote_init_slurm ;;
    *) rtp_remote_die "--launch $1: want local, ssh or slurm" ;;
    esac
}

rtp_remote_start() {
    case $RTP_REMOTE_MODE in
    ssh) rtp_remote_start_ssh ;;
    slurm) rtp_remote_start_slurm ;;
    esac
}

rtp_remote_cleanup() {
    case $RTP_REMOTE_MODE in
    ssh) rtp_remote_cleanup_ssh ;;
    slurm) rtp_remote_cleanup_slurm ;;
    esac
}
