#!/usr/bin/env bash
# Every header of the project compiles on its own, included twice.
exec "$RTP_ROOT/scripts/check-headers.sh" cc
