# tests/lib/stages.sh: what the shell tests that start stages by hand
# share: the pids they started, one way to stop them (a stopped stage
# included), and the checks that nothing is left behind — processes, socket
# files, /dev/shm segments. Sourced after tests/lib/tap.sh.
# shellcheck shell=bash
#
#   pids+=($!)               the caller records what it started in `pids`
#   stages_stop              SIGCONT and SIGTERM to every pid in `pids`
#                            (CONT: a SIGSTOPped stage takes its TERM now),
#                            SIGKILL to any still alive after 3 s, waits for
#                            them, empties `pids`. Safe to call twice: the
#                            EXIT trap of a test that already stopped.
#   stages_trap [DIR...]     on EXIT: stages_stop, then rm -rf DIR...
#   stages_wait_log FILE ERE SECONDS [PID]
#                            0 once FILE has a line matching ERE; gives up
#                            after SECONDS, or at once when PID has exited
#                            (then FILE is looked at one last time)
#   stages_procs PATTERN     the pids of processes whose command line has
#                            PATTERN (none: empty)
#   stages_segs ERE          the /dev/shm entries whose names match ERE
#   stages_socks DIR         the socket files under DIR (none or no DIR: empty)
#   stages_check_left WHAT PATTERN [ERE [DIR]]
#                            the checks: no process mentions PATTERN, no
#                            /dev/shm entry matches ERE (when given), no
#                            socket file is left under DIR (when given)

[ -n "${stages_sh_loaded:-}" ] && return 0
stages_sh_loaded=1
pids=()
stages_dirs=()

stages_stop() {
    local p i alive
    for p in "${pids[@]+"${pids[@]}"}"; do
        kill -TERM "$p" 2>/dev/null
        kill -CONT "$p" 2>/dev/null
    done
    for ((i = 0; i < 60; i++)); do
        alive=0
        for p in "${pids[@]+"${pids[@]}"}"; do kill -0 "$p" 2>/dev/null && alive=1; done
        [ $alive -eq 0 ] && break
        sleep 0.05
    done
    for p in "${pids[@]+"${pids[@]}"}"; do kill -KILL "$p" 2>/dev/null; done
    for p in "${pids[@]+"${pids[@]}"}"; do wait "$p" 2>/dev/null; done
    pids=()
}

stages_on_exit() {
    stages_stop
    [ ${#stages_dirs[@]} -gt 0 ] && [ -z "${KEEP:-}" ] && rm -rf "${stages_dirs[@]}"
    return 0
}

stages_trap() {
    stages_dirs+=("$@")
    trap stages_on_exit EXIT
}

stages_wait_log() { # file ere seconds [pid]
    local f=$1 ere=$2 n=$(($3 * 20)) pid=${4:-} i
    for ((i = 0; i < n; i++)); do
        grep -q -E -- "$ere" "$f" 2>/dev/null && return 0
        [ -n "$pid" ] && ! kill -0 "$pid" 2>/dev/null && break
        sleep 0.05
    done
    grep -q -E -- "$ere" "$f" 2>/dev/null
}

stages_procs() { pgrep -f -- "$1" 2>/dev/null | grep -v -x "$$" | tr '\n' ' ' | sed 's/ $//'; }

stages_segs() {
    local f out=
    for f in /dev/shm/*; do
        [ -e "$f" ] && [[ ${f##*/} =~ $1 ]] && out+="${out:+ }${f##*/}"
    done
    echo "$out"
}

stages_socks() { [ -d "$1" ] && find "$1" -type s 2>/dev/null | tr '\n' ' ' | sed 's/ $//'; }

stages_check_left() { # what pattern [ere [dir]]
    local what=$1 left
    left=$(stages_procs "$2")
    [ -z "$left" ]; ok $? "$what: no process left (${left:-none})"
    if [ -n "${3:-}" ]; then
        left=$(stages_segs "$3")
        [ -z "$left" ]; ok $? "$what: no shared-memory segment left (${left:-none})"
    fi
    if [ -n "${4:-}" ]; then
        left=$(stages_socks "$4")
        [ -z "$left" ]; ok $? "$what: no socket file left under $4 (${left:-none})"
    fi
}
