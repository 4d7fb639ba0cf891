# Sourced by the GUI tests and bench: xvfb_start LOG SIZE DISPLAY...
# starts Xvfb on the first free display of the list (-nolisten tcp), waits
# for its socket, and sets XVFB_PID and DISPLAY; returns 1 when none came up.
xvfb_start() {
    local log=$1 size=$2 d
    shift 2
    XVFB_PID=
    for d in "$@"; do
        [ -e /tmp/.X11-unix/X$d ] || [ -e /tmp/.X$d-lock ] && continue
        Xvfb :$d -nolisten tcp -screen 0 "$size" >"$log" 2>&1 &
        XVFB_PID=$!
        for _ in $(seq 50); do
            [ -e /tmp/.X11-unix/X$d ] && break
            kill -0 $XVFB_PID 2>/dev/null || break
            sleep 0.1
        done
        if [ -e /tmp/.X11-unix/X$d ] && kill -0 $XVFB_PID 2>/dev/null; then
            export DISPLAY=:$d
            return 0
        fi
        kill $XVFB_PID 2>/dev/null
        wait $XVFB_PID 2>/dev/null
        XVFB_PID=
    done
    return 1
}
