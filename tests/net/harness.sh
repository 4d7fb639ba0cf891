# tests/net/harness.sh: sourced by the cluster tests. Starts real munge,
# slurmctld/slurmd, sshd and network namespaces inside $RTP_TMP, records
# every PID and namespace, and stops and removes them all on exit.
# shellcheck shell=bash

# shellcheck source=tests/lib/tap.sh
. "$(dirname "${BASH_SOURCE[0]}")/../lib/tap.sh"

H_PIDS=()
H_NETNS=()
H_DIR=
H_TAG=

# h_init NAME: a private 0700 work dir under $RTP_TMP and the exit trap.
h_init() {
    local base=${RTP_TMP:-/tmp}
    H_TAG=$1.$$
    H_DIR=$(mktemp -d "$base/net-$1.XXXXXX") || exit 1
    chmod 700 "$H_DIR"
    trap h_cleanup EXIT
    trap 'exit 130' INT TERM
}

# h_free_port: prints a tcp port nobody listens on now.
h_free_port() {
    python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'
}

# h_bg NAME CMD...: starts CMD in the background, output to $H_DIR/NAME.log.
h_bg() {
    local name=$1; shift
    "$@" >"$H_DIR/$name.log" 2>&1 &
    local pid=$!
    H_PIDS+=("$pid")
    echo "$pid" >"$H_DIR/$name.pid"
    eval "H_PID_${name//[^A-Za-z0-9_]/_}=$pid"
}

# h_wait SECONDS CMD...: retries CMD every 0.2 s; 0 once it succeeds.
h_wait() {
    local limit=$1; shift
    local end=$((SECONDS + limit))
    while [ $SECONDS -lt $end ]; do
        "$@" >/dev/null 2>&1 && return 0
        sleep 0.2
    done
    return 1
}

# h_stop_pid PID: TERM, then KILL after 3 s; reaps it.
h_stop_pid() {
    local pid=$1 i
    kill -0 "$pid" 2>/dev/null || { wait "$pid" 2>/dev/null; return 0; }
    kill -TERM "$pid" 2>/dev/null
    for i in $(seq 30); do
        kill -0 "$pid" 2>/dev/null || break
        sleep 0.1
    done
    kill -KILL "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
    return 0
}

# h_children PID: PIDs of all descendants of PID (deepest last).
h_children() {
    local c
    for c in $(pgrep -P "$1" 2>/dev/null); do
        echo "$c"
        h_children "$c"
    done
}

# h_teardown: stops every recorded process (and its subtree), deletes the
# namespaces and links, removes $H_DIR (kept when RTP_KEEP is set).
h_teardown() {
    local i pid ns c l
    # jobs of the test cluster first, while its daemons still run
    if [ -n "${H_SLURM_CONF:-}" ] && [ -n "${H_PID_slurmctld:-}" ] &&
        kill -0 "$H_PID_slurmctld" 2>/dev/null; then
        SLURM_CONF=$H_SLURM_CONF scancel -u "$(id -un)" 2>/dev/null
        h_wait 10 bash -c "[ -z \"\$(SLURM_CONF='$H_SLURM_CONF' squeue -h 2>/dev/null)\" ]"
    fi
    for ((i = ${#H_PIDS[@]} - 1; i >= 0; i--)); do
        pid=${H_PIDS[i]}
        # daemons started through `ip netns exec` or a wrapper: stop the
        # whole subtree we started
        for c in $(h_children "$pid"); do kill -TERM "$c" 2>/dev/null; done
        h_stop_pid "$pid"
    done
    for ((i = ${#H_NETNS[@]} - 1; i >= 0; i--)); do
        ns=${H_NETNS[i]}
        ip netns pids "$ns" 2>/dev/null | xargs -r kill -KILL 2>/dev/null
        ip netns del "$ns" 2>/dev/null
    done
    for l in "${H_LINKS[@]}"; do ip link del "$l" 2>/dev/null; done
    for l in "${H_RMDIRS[@]}"; do rmdir "$l" 2>/dev/null; done
    H_PIDS=(); H_NETNS=(); H_LINKS=(); H_RMDIRS=()
    # a failed run keeps its logs (under RTP_TMP, which run-tests.sh keeps
    # then too), as RTP_KEEP does
    if [ -n "$H_DIR" ] && [ "$tap_failed" -gt 0 ]; then
        echo "# logs kept: $H_DIR"
    elif [ -n "$H_DIR" ] && [ -z "${RTP_KEEP:-}" ]; then
        rm -rf "$H_DIR"
    fi
}

h_cleanup() {
    local rc=$?
    h_teardown
    [ "$tap_failed" -gt 0 ] && [ "$rc" -eq 0 ] && rc=1
    exit "$rc"
}

# h_need_root WHAT: true when root; otherwise skips WHAT, saying why.
h_need_root() {
    [ "$(id -u)" = 0 ] && return 0
    skip "$1 needs root (daemons, namespaces)"
    return 1
}

# h_need_cmd CMD PACKAGE...: fails the test when CMD is missing.
h_need_cmd() {
    local c=$1; shift
    command -v "$c" >/dev/null 2>&1 || [ -x "/usr/sbin/$c" ] && return 0
    fail "$c not installed (apt-get install -y $*; scripts/install-deps.sh should)"
    return 1
}

# h_leftovers TAG: prints processes still running whose command line names
# the harness dir or namespaces of this run (none expected after teardown).
h_leftovers() {
    local dir=$1 ns
    pgrep -af -- "$dir" 2>/dev/null | grep -v -e pgrep -e "$$" || true
    for ns in $(ip netns list 2>/dev/null | awk '{print $1}'); do
        case $ns in *-$$) echo "netns $ns" ;; esac
    done
    ip -o link 2>/dev/null | grep -e "rtp0-$$" -e "rv.*-$$" || true
}
H_LINKS=()
H_RMDIRS=()

# h_alive PID...: all still running
h_alive() {
    local p
    for p in "$@"; do kill -0 "$p" 2>/dev/null || return 1; done
}

# h_gone PID...: none running (and no zombie of ours)
h_gone() {
    local p
    for p in "$@"; do
        if kill -0 "$p" 2>/dev/null; then return 1; fi
    done
}

# ---- munge ---------------------------------------------------------------

# h_munge_start: munged with its own key, socket, pid, log and seed files.
# Sets H_MUNGE_SOCK.
h_munge_start() {
    local d=$H_DIR/munge
    mkdir -m 700 -p "$d"
    dd if=/dev/urandom of="$d/munge.key" bs=1024 count=1 status=none
    chmod 400 "$d/munge.key"
    H_MUNGE_SOCK=$d/munge.socket
    h_bg munged /usr/sbin/munged -F -f --socket="$H_MUNGE_SOCK" \
        --key-file="$d/munge.key" --pid-file="$d/munged.pid" \
        --log-file="$d/munged.log" --seed-file="$d/munged.seed" --num-threads=2
    h_wait 10 bash -c "munge -n -S '$H_MUNGE_SOCK' | unmunge -S '$H_MUNGE_SOCK'"
}

# ---- SLURM ---------------------------------------------------------------

# h_slurm_start [CPUS [NODE=ADDR@NETNS ...]]: slurmctld and slurmd, partition
# debug. Without NODE arguments one node "localhost" on loopback with CPUS
# (default 8) CPUs; with them one slurmd per node inside its namespace
# (h_netns_host) and slurmctld on the switch address $H_NET.1. Exports
# SLURM_CONF so srun/sinfo in this shell use it. Needs h_munge_start.
h_slurm_start() {
    local cpus=${1:-8} d=$H_DIR/slurm
    shift
    local nodes=("$@") ctlhost=localhost nodelines names n
    if [ ${#nodes[@]} -eq 0 ]; then
        nodelines="NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=1000 State=UNKNOWN"
        names=localhost
    else
        ctlhost="localhost($H_NET.1)"
        nodelines= names=
        for n in "${nodes[@]}"; do
            local name=${n%%=*} rest=${n#*=}
            nodelines+="NodeName=$name NodeAddr=${rest%@*} CPUs=$cpus RealMemory=1000 State=UNKNOWN"$'\n'
            names+=${names:+,}$name
        done
    fi
    mkdir -p "$d/state" "$d/spool" "$d/log"
    chmod 700 "$d"
    local cport dport sport
    cport=$(h_free_port); dport=$(h_free_port); sport=$(h_free_port)
    while [ "$dport" = "$cport" ]; do dport=$(h_free_port); done
    H_SLURM_CONF=$d/slurm.conf
    cat >"$H_SLURM_CONF" <<EOF
# generated by tests/net/harness.sh for one test run
ClusterName=rtptest
SlurmctldHost=$ctlhost
SlurmctldPort=$cport
SlurmdPort=$dport
SrunPortRange=$sport-$((sport + 50))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$H_MUNGE_SOCK
CredType=cred/munge
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool/%n
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd-%n.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd-%n.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
MpiDefault=none
SwitchType=switch/none
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
PlugStackConfig=$d/plugstack.conf
ReturnToService=2
SlurmdParameters=config_overrides
SlurmdTimeout=30
InactiveLimit=0
KillWait=2
MinJobAge=10
$nodelines
PartitionName=debug Nodes=$names Default=YES MaxTime=INFINITE State=UP
EOF
    : >"$d/plugstack.conf"
    export SLURM_CONF=$H_SLURM_CONF
    h_bg slurmctld /usr/sbin/slurmctld -D -i -f "$H_SLURM_CONF"
    h_wait 20 scontrol ping || return 1
    # slurmd double-forks a slurmstepd per step: keep those (and the tasks)
    # our descendants, so that teardown stops and reaps every one
    local reaper=${BASH_SOURCE[0]%/*}/reaper.py
    if [ ${#nodes[@]} -eq 0 ]; then
        mkdir -p "$d/spool/localhost"
        h_bg slurmd python3 "$reaper" /usr/sbin/slurmd -D -f "$H_SLURM_CONF" -N localhost
    else
        for n in "${nodes[@]}"; do
            local name=${n%%=*}
            mkdir -p "$d/spool/$name"
            # nsenter, not ip netns exec: that remounts /sys, and slurmd
            # wants the cgroup file system under it
            h_bg "slurmd_$name" nsenter --net="/run/netns/${n##*@}" python3 "$reaper" \
                /usr/sbin/slurmd -D -f "$H_SLURM_CONF" -N "$name"
        done
    fi
    h_wait 30 bash -c "[ \$(sinfo -h -n '$names' -o '%T %D' | awk '\$1 ~ /^(idle|mixed|allocated)/ { n += \$2 } END { print n + 0 }') -eq $(($(tr -cd , <<<"$names" | wc -c) + 1)) ]"
}

# ---- sshd ----------------------------------------------------------------

# h_sshd_start [NETNS ADDR]: sshd on a free port with its own host key and
# a test user key authorized through AuthorizedKeysFile in $H_DIR. Without
# NETNS it listens on 127.0.0.1. Sets H_SSH_PORT, H_SSH_KEY, H_SSH_CONFIG
# (an ssh client config file: BatchMode, the key, the port, no host-key
# prompts) and H_SSH_OPTS (the same as -o/-i/-p options).
h_sshd_start() {
    local ns=${1:-} addr=${2:-127.0.0.1}
    local d=$H_DIR/ssh
    mkdir -m 700 -p "$d"
    [ -f "$d/user_key" ] || ssh-keygen -q -t ed25519 -N '' -f "$d/user_key" -C rtp-test
    cp "$d/user_key.pub" "$d/authorized_keys"
    chmod 600 "$d/authorized_keys"
    local tag=${ns:-lo}
    ssh-keygen -q -t ed25519 -N '' -f "$d/host_key_$tag" -C "rtp-test-host-$tag"
    local port=${H_SSH_PORT:-}
    [ -n "$port" ] || port=$(h_free_port)
    H_SSH_PORT=$port
    if [ ! -d /run/sshd ]; then # privilege separation dir sshd insists on
        mkdir -m 755 /run/sshd && H_RMDIRS+=(/run/sshd)
    fi
    cat >"$d/sshd_config_$tag" <<EOF
Port $port
ListenAddress $addr
HostKey $d/host_key_$tag
PidFile $d/sshd_$tag.pid
AuthorizedKeysFile $d/authorized_keys
PasswordAuthentication no
KbdInteractiveAuthentication no
PubkeyAuthentication yes
PermitRootLogin prohibit-password
StrictModes no
UsePAM no
PrintMotd no
AcceptEnv RTP_* LANG
Subsystem sftp internal-sftp
EOF
    if [ -n "$ns" ]; then
        h_bg "sshd_$tag" ip netns exec "$ns" /usr/sbin/sshd -D -e -f "$d/sshd_config_$tag"
    else
        h_bg "sshd_$tag" /usr/sbin/sshd -D -e -f "$d/sshd_config_$tag"
    fi
    H_SSH_KEY=$d/user_key
    H_SSH_CONFIG=$d/ssh_config
    cat >"$H_SSH_CONFIG" <<EOF
Host *
    Port $port
    IdentityFile $H_SSH_KEY
    IdentitiesOnly yes
    BatchMode yes
    StrictHostKeyChecking no
    UserKnownHostsFile /dev/null
    LogLevel ERROR
    ConnectTimeout 5
EOF
    H_SSH_OPTS="-F $H_SSH_CONFIG"
    h_wait 15 ssh -F "$H_SSH_CONFIG" "$addr" true
}

# ---- network namespaces --------------------------------------------------

# h_netns_switch: a namespace rtp-sw-$$ holding bridge "br0" (the switch),
# linked to this host as $H_NET.1/24 (H_NET is 10.77.N with N from the PID,
# so that concurrent runs do not collide). Every h_netns_host joins the same
# switch, so hosts reach each other and this one without IP forwarding.
h_netns_switch() {
    H_NET=10.77.$(($$ % 200 + 20))
    H_SW=rtp-sw-$$
    ip netns add "$H_SW" || return 1
    H_NETNS+=("$H_SW")
    ip netns exec "$H_SW" ip link add br0 type bridge &&
        ip netns exec "$H_SW" ip link set br0 up &&
        ip link add "rtp0-$$" type veth peer name p0 netns "$H_SW" || return 1
    H_LINKS+=("rtp0-$$")
    ip addr add "$H_NET.1/24" dev "rtp0-$$" &&
        ip link set "rtp0-$$" up &&
        ip netns exec "$H_SW" ip link set p0 master br0 &&
        ip netns exec "$H_SW" ip link set p0 up
}

# h_netns_host INDEX: namespace rtp-hINDEX-$$ on the switch with address
# $H_NET.(10+INDEX). Sets H_NS and H_NS_ADDR.
h_netns_host() {
    local idx=$1
    H_NS=rtp-h$idx-$$
    H_NS_ADDR=$H_NET.$((10 + idx))
    ip netns add "$H_NS" || return 1
    H_NETNS+=("$H_NS")
    ip netns exec "$H_SW" ip link add "p$idx" type veth peer name eth0 netns "$H_NS" &&
        ip netns exec "$H_SW" ip link set "p$idx" master br0 &&
        ip netns exec "$H_SW" ip link set "p$idx" up &&
        ip netns exec "$H_NS" ip addr add "$H_NS_ADDR/24" dev eth0 &&
        ip netns exec "$H_NS" ip link set eth0 up &&
        ip netns exec "$H_NS" ip link set lo up
}

# ---- the launcher --------------------------------------------------------

# h_launcher: sets H_LAUNCHER to scripts/rtpara; fails when it lacks the
# ssh and slurm modes.
h_launcher() {
    local root=${RTP_ROOT:?run through make check}
    "$root/scripts/rtpara" --help 2>&1 | grep -q -- '--hosts' || return 1
    H_LAUNCHER=$root/scripts/rtpara
}

# h_snapshot_bin: copies the stage programs from $RTP_BIN into $H_DIR/bin and
# points RTP_BIN (and BIN) there, so that a rebuild during the test (several
# people share one tree) cannot change the binaries between two runs.
h_snapshot_bin() {
    local p
    mkdir -p "$H_DIR/bin"
    for p in rtp-loader rtp-raycaster rtp-raycaster-egl rtp-compositor rtp-snap \
        rtp-viewer rtp-keygen rtp-phantom net-inject imgcmp; do
        [ -x "$RTP_BIN/$p" ] && cp "$RTP_BIN/$p" "$H_DIR/bin/$p"
    done
    export RTP_BIN=$H_DIR/bin
    BIN=$RTP_BIN
}

# ---- end-to-end runs (e2e-ssh.sh, e2e-slurm.sh) ----------------------------

# h_e2e_volume: the test volume, a 64x48x40 u8 torus, in $H_VOL (checked).
h_e2e_volume() {
    H_VOL=$H_DIR/torus.dat
    "$RTP_BIN/rtp-phantom" --kind torus --out "$H_VOL" --sizes 64x48x40 --type u8 --quiet
    check "test volume 64x48x40" test -s "$H_VOL"
}

# h_e2e_run NAME DECOMP [launcher options]: 2 frames of 128x128 of $H_VOL
# by 4 raycasters into $H_DIR/o-NAME, the launcher's output in
# $H_DIR/NAME.log; checks that it exits 0 with no frame degraded.
h_e2e_run() {
    local name=$1 dc=$2; shift 2
    timeout 120 "$H_LAUNCHER" "$@" -r 4 -t "$dc" -s 64x48x40 -i "$H_VOL" -w 128x128 \
        -a --out "$H_DIR/o-$name" --frames 2 --timeout-ms 30000 --deadline-ms 20000 \
        >"$H_DIR/$name.log" 2>&1
    local st=$?
    check "$name: launcher exits 0 ($(grep -v -e pyenv -e '^rm: ' "$H_DIR/$name.log" | tail -1))" test $st -eq 0
    check "$name: no frame degraded" grep -q ', 0 degraded' "$H_DIR/$name.log"
}

# h_e2e_same REF OTHER WHAT: both frames of runs REF and OTHER agree, colour
# within 2 and depth within 1e-4 relative, on 99.9 % of the pixels.
h_e2e_same() {
    local f out
    for f in 0000 0001; do
        out=$("$RTP_BIN/imgcmp" --tol 2 --frac 0.999 "$H_DIR/o-$1/frame-$f.png" "$H_DIR/o-$2/frame-$f.png" 2>&1)
        check "$3: frame $f colour: $out" test $? -eq 0
        out=$("$RTP_BIN/imgcmp" --rel 1 --tol 1e-4 --frac 0.999 "$H_DIR/o-$1/frame-$f.pfm" "$H_DIR/o-$2/frame-$f.pfm" 2>&1)
        check "$3: frame $f depth: $out" test $? -eq 0
    done
}

# h_e2e_finish: stops everything the test started, checks that the daemons
# are gone and nothing of this run is left, and exits with the test's status.
h_e2e_finish() {
    local pids=("${H_PIDS[@]}") dir=$H_DIR left
    h_teardown
    check "daemons stopped" h_gone "${pids[@]}"
    # (a SIGKILLed launcher's watchdog lingers for its grace period)
    for _ in $(seq 50); do
        left=$(h_leftovers "$dir")
        [ -z "$left" ] && break
        sleep 0.2
    done
    check "nothing left from this test${left:+: $left}" test -z "$left"
    exit $((tap_failed > 0))
}
