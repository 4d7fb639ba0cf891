/* tools/record: rtp-record and rtp-replay, which capture what an endpoint
 * sends and play recorded messages into an endpoint, checking its replies.
 * Shared here: socket specs ("name=type,bind|connect,endpoint") and the
 * tolerant comparison of two messages. */
#ifndef RTP_TOOLS_RECORD_TOOL_H
#define RTP_TOOLS_RECORD_TOOL_H

#include "proto/net.h"
#include "proto/record.h"

#define RTP_TOOL_SOCKETS_MAX 8

struct rtp_tool_sock {
    char name[RTP_REC_CHANNEL_MAX + 1];
    int type; /* ZMQ_PUB, ... */
    bool bind;
    char endpoint[256];
    void *sock;
};

/* Parses "name=type,bind|connect,endpoint" (type: pub sub push pull req rep).
 * Returns 0 or RTP_EINVAL with diag naming the bad part. */
int rtp_tool_parse_sock(const char *spec, struct rtp_tool_sock *out, struct rtp_diag *diag);

/* What may differ between a recorded and a new message. Timing fields
 * (render_ms, composite_ms, total_ms, heartbeat times, pids, hosts) never
 * count. Pixels: a pixel is bad when a colour channel differs by more than
 * color, or its depth by more than depth * max(1, |d|) (inf must match
 * inf), or a curvature by more than curv * max(1, |k|); at most frac of
 * the pixels may be bad. */
struct rtp_tolerance {
    int color;
    double depth;
    double curv;
    double frac;
};

/* Parses "color=2,depth=1e-4,curv=1e-3,frac=0.001"; missing keys are 0. */
int rtp_tool_parse_tolerance(const char *s, struct rtp_tolerance *out, struct rtp_diag *diag);

/* Compares two encoded messages. Returns 0 when they match within tol,
 * RTP_ERANGE with diag saying what differs, or a decode error. */
int rtp_tool_compare(const uint8_t *want, size_t want_len, const uint8_t *got, size_t got_len,
                     const struct rtp_tolerance *tol, struct rtp_diag *diag);

#endif
