#!/usr/bin/env bash
# Validates every GLSL stage (joined with shaders/lib/*.glsl as the runtime
# does) with glslangValidator, for #version 450 core and 330 core.
root=${RTP_ROOT:-$(cd "$(dirname "$0")/../.." && pwd)}
cd "$root" || exit 1
exec scripts/check-shaders.sh shaders/*.vert shaders/*.frag shaders/lib/*.glsl
