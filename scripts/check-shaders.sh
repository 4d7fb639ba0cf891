#!/usr/bin/env bash
# Validates every stage shader with glslangValidator after joining it the way
# the runtime does (raycaster/program.c): "#version 450 core" (and 330 core),
# then for a fragment or compute stage every shaders/lib/*.glsl in name order,
# then the stage; fragment stages with no variant #define and with all of
# RTP_CUBIC RTP_SKIP RTP_HESS RTP_COUNT RTP_PROXY RTP_WHOLE RTP_ONE_LAYER, and
# the same with RTP_MULTI for RTP_ONE_LAYER (several surfaces).
# Prints "ok - shader X (version)".
# Usage: check-shaders.sh FILE...   (lib pieces among FILEs are joined)
set -u
if ! command -v glslangValidator >/dev/null; then
    echo "not ok - glslangValidator not found (Debian package glslang-tools)"
    exit 1
fi
tmp=$(mktemp -d /tmp/rtp-shaders.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
stages=(); libs=()
for f in "$@"; do
    case $f in
        */lib/*.glsl) libs+=("$f") ;;
        *.vert|*.frag|*.comp) stages+=("$f") ;;
    esac
done
mapfile -t libs < <(printf '%s\n' "${libs[@]}" | sort)
rc=0
for f in "${stages[@]}"; do
    ext=${f##*.}
    variants=(none)
    [ "$ext" = vert ] || variants=(none all multi)
    for ver in 450 330; do
      for var in "${variants[@]}"; do
        [ "$ext" = comp ] && [ $ver = 330 ] && continue
        j=$tmp/$(basename "${f%.*}").$ver.$var.$ext
        { echo "#version $ver core"
          if [ $var = all ]; then
              printf '#define %s 1\n' RTP_CUBIC RTP_SKIP RTP_HESS RTP_COUNT RTP_PROXY RTP_WHOLE \
                  RTP_ONE_LAYER
          elif [ $var = multi ]; then
              printf '#define %s 1\n' RTP_CUBIC RTP_SKIP RTP_HESS RTP_COUNT RTP_PROXY RTP_WHOLE \
                  RTP_MULTI
          fi
          if [ "$ext" != vert ]; then cat "${libs[@]}"; fi
          cat "$f"; } >"$j"
        if log=$(glslangValidator "$j" 2>&1); then
            echo "ok - shader $f ($ver core, variant $var, libs: ${#libs[@]})"
        else
            echo "not ok - shader $f ($ver core, variant $var)"
            echo "$log" | sed 's/^/#   /'
            rc=1
        fi
      done
    done
done
[ ${#stages[@]} -gt 0 ] || { echo "not ok - no stage shaders given"; rc=1; }
exit $rc
