/* net-inject: an intruder for the end-to-end tests. Connects a PUSH to EP
 * (with whatever RTP_CURVE_DIR / RTP_CURVE_CLIENT say, or with no key at
 * all) and sends framelets that would spoil the picture if accepted.
 * Usage: net-inject --ep EP --kind good|forged [--no-key] [--ms N] */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include <zmq.h>

#include "proto/curve.h"
#include "proto/net.h"

static uint64_t ms_now(void)
{
    return rtp_now_us() / 1000;
}

int main(int argc, char **argv)
{
    const char *ep = NULL, *kind = "good";
    bool nokey = false;
    int ms = 3000;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--ep") == 0 && i + 1 < argc)
            ep = argv[++i];
        else if (strcmp(argv[i], "--kind") == 0 && i + 1 < argc)
            kind = argv[++i];
        else if (strcmp(argv[i], "--ms") == 0 && i + 1 < argc)
            ms = atoi(argv[++i]);
        else if (strcmp(argv[i], "--no-key") == 0)
            nokey = true;
        else {
            fprintf(stderr, "usage: net-inject --ep EP --kind good|forged [--no-key] [--ms N]\n");
            return 2;
        }
    }
    if (!ep || (strcmp(kind, "good") != 0 && strcmp(kind, "forged") != 0)) {
        fprintf(stderr, "net-inject: need --ep and --kind good|forged\n");
        return 2;
    }
    /* a white 128x128 framelet of rank 0 for frame ids 0..63: accepted, it
     * would replace tiles or win every depth test (depth 0) */
    enum { W = 128, H = 128 };
    static uint8_t bgr[W * H * 3];
    static float depth[W * H];
    memset(bgr, 0xff, sizeof bgr);
    struct rtp_msg m;
    memset(&m, 0, sizeof m);
    m.type = RTP_MSG_FRAMELET;
    struct rtp_framelet *f = &m.u.framelet;
    f->decomp = RTP_DECOMP_OBJECT;
    f->nlayers = 1;
    f->width = f->w = W;
    f->height = f->h = H;
    f->bgr = bgr;
    f->depth = (const uint8_t *)depth;
    size_t cap = rtp_msg_encoded_size(&m) + 16;
    uint8_t *buf = malloc(cap);
    struct rtp_diag d = {{0}};
    void *ctx = zmq_ctx_new();
    void *s = zmq_socket(ctx, ZMQ_PUSH);
    int zero = 0, rc = 0;
    zmq_setsockopt(s, ZMQ_LINGER, &zero, sizeof zero);
    if (!nokey && rtp_curve_apply(ctx, s, ep, false, &d) != 0) {
        fprintf(stderr, "net-inject: %s\n", d.msg);
        rc = 1;
        goto out;
    }
    if (zmq_connect(s, ep) != 0) {
        fprintf(stderr, "net-inject: %s: %s\n", ep, zmq_strerror(errno));
        rc = 1;
        goto out;
    }
    long sent = 0;
    uint64_t end = ms_now() + (uint64_t)ms;
    while (ms_now() < end) {
        for (uint32_t id = 0; id < 64; id++) {
            f->frame_id = id;
            size_t len = 0;
            if (!buf || rtp_msg_encode(&m, buf, cap, &len, &d) != 0) {
                fprintf(stderr, "net-inject: encode: %s\n", d.msg);
                rc = 1;
                goto out;
            }
            if (strcmp(kind, "forged") == 0) {
                /* well authenticated, bad content: a length field that lies */
                buf[8] ^= 0x40;
            }
            if (zmq_send(s, buf, len, ZMQ_DONTWAIT) >= 0)
                sent++;
        }
        usleep(20000);
    }
    printf("net-inject: %ld framelets queued to %s (%s%s)\n", sent, ep, kind,
           nokey ? ", no key" : "");
out:
    zmq_close(s);
    zmq_ctx_term(ctx);
    free(buf);
    return rc;
}
