/* net-inject: an intruder for the end-to-end tests. Connects to EP (with
 * whatever RTP_CURVE_DIR / RTP_CURVE_CLIENT say, or with no key at all) and
 * sends what would spoil or stop the run if accepted:
 *   good|forged  PUSH white framelets of rank 0 for frame ids 0..63 (forged:
 *                with a length field that lies), for --ms or until the
 *                file --until names exists, whichever comes first
 *   framelet     PUSH --count white framelets of rank 0 for frame --id,
 *                taking up to --ms to deliver them
 *   frame        PUSH --count white FRAMEs for frame --id (a viewer's PULL)
 *   subflood     XSUB: --count subscription messages to a PUB, then stays
 *                connected for --ms
 * Usage: net-inject --ep EP --kind KIND [--no-key] [--ms N] [--until FILE]
 *                   [--count N] [--id N] [--size WxH] */
#include <errno.h>
#include <inttypes.h>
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

struct opts {
    const char *ep, *kind, *until;
    bool nokey;
    int ms;
    long count;
    uint64_t id;
    uint32_t w, h;
};

static void usage(void)
{
    fprintf(stderr, "usage: net-inject --ep EP --kind good|forged|framelet|frame|subflood "
                    "[--no-key] [--ms N] [--until FILE] [--count N] [--id N] [--size WxH]\n");
}

static int parse(int argc, char **argv, struct opts *o)
{
    *o = (struct opts){
        .kind = "good", .ms = 3000, .count = 1, .id = UINT64_C(1) << 63, .w = 128, .h = 128};
    bool count_given = false;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--ep") == 0 && i + 1 < argc)
            o->ep = argv[++i];
        else if (strcmp(argv[i], "--kind") == 0 && i + 1 < argc)
            o->kind = argv[++i];
        else if (strcmp(argv[i], "--ms") == 0 && i + 1 < argc)
            o->ms = atoi(argv[++i]);
        else if (strcmp(argv[i], "--until") == 0 && i + 1 < argc)
            o->until = argv[++i];
        else if (strcmp(argv[i], "--count") == 0 && i + 1 < argc) {
            o->count = atol(argv[++i]);
            count_given = true;
        } else if (strcmp(argv[i], "--id") == 0 && i + 1 < argc)
            o->id = strtoull(argv[++i], NULL, 0);
        else if (strcmp(argv[i], "--size") == 0 && i + 1 < argc) {
            if (sscanf(argv[++i], "%ux%u", &o->w, &o->h) != 2 || !o->w || !o->h || o->w > 4096 ||
                o->h > 4096) {
                fprintf(stderr, "net-inject: --size '%s': want WxH up to 4096\n", argv[i]);
                return 2;
            }
        } else if (strcmp(argv[i], "--no-key") == 0)
            o->nokey = true;
        else {
            usage();
            return 2;
        }
    }
    if (strcmp(o->kind, "subflood") == 0 && !count_given)
        o->count = 500;
    if (!o->ep || (strcmp(o->kind, "good") != 0 && strcmp(o->kind, "forged") != 0 &&
                   strcmp(o->kind, "framelet") != 0 && strcmp(o->kind, "frame") != 0 &&
                   strcmp(o->kind, "subflood") != 0)) {
        usage();
        return 2;
    }
    return 0;
}

/* A white framelet (rank 0, object space, depth 0: it would win every
 * depth test) or FRAME of o's size in *m; the planes are the caller's. */
static void white_msg(const struct opts *o, struct rtp_msg *m, uint8_t *bgr, float *depth)
{
    memset(m, 0, sizeof *m);
    memset(bgr, 0xff, (size_t)o->w * o->h * 3);
    memset(depth, 0, (size_t)o->w * o->h * sizeof(float));
    if (strcmp(o->kind, "frame") == 0) {
        m->type = RTP_MSG_FRAME;
        m->u.frame.frame_id = o->id;
        m->u.frame.width = o->w;
        m->u.frame.height = o->h;
        m->u.frame.bgr = bgr;
        m->u.frame.depth = (const uint8_t *)depth;
        return;
    }
    m->type = RTP_MSG_FRAMELET;
    struct rtp_framelet *f = &m->u.framelet;
    f->frame_id = o->id;
    f->decomp = RTP_DECOMP_OBJECT;
    f->nlayers = 1;
    f->width = f->w = o->w;
    f->height = f->h = o->h;
    f->bgr = bgr;
    f->depth = (const uint8_t *)depth;
}

/* good, forged, framelet, frame: PUSH encoded messages. */
static int push_msgs(void *s, const struct opts *o, long *sent)
{
    struct rtp_msg m;
    struct rtp_diag d = {{0}};
    uint8_t *bgr = malloc((size_t)o->w * o->h * 3);
    float *depth = malloc((size_t)o->w * o->h * sizeof(float));
    uint8_t *buf = NULL;
    int rc = 1;
    if (!bgr || !depth)
        goto out_free;
    white_msg(o, &m, bgr, depth);
    size_t cap = rtp_msg_encoded_size(&m) + 16, len = 0;
    if (!(buf = malloc(cap)))
        goto out_free;
    bool loop = strcmp(o->kind, "good") == 0 || strcmp(o->kind, "forged") == 0;
    if (!loop) {
        /* one message (or --count) for one frame id, then the linger */
        if (rtp_msg_encode(&m, buf, cap, &len, &d) != 0) {
            fprintf(stderr, "net-inject: encode: %s\n", d.msg);
            goto out_free;
        }
        for (long i = 0; i < o->count; i++)
            if (zmq_send(s, buf, len, 0) >= 0)
                (*sent)++;
        rc = 0;
        goto out_free;
    }
    uint64_t end = ms_now() + (uint64_t)o->ms;
    while (ms_now() < end && !(o->until && access(o->until, F_OK) == 0)) {
        for (uint32_t id = 0; id < 64; id++) {
            m.u.framelet.frame_id = id;
            if (rtp_msg_encode(&m, buf, cap, &len, &d) != 0) {
                fprintf(stderr, "net-inject: encode: %s\n", d.msg);
                goto out_free;
            }
            if (strcmp(o->kind, "forged") == 0) {
                /* well authenticated, bad content: a length field that lies */
                buf[8] ^= 0x40;
            }
            if (zmq_send(s, buf, len, ZMQ_DONTWAIT) >= 0)
                (*sent)++;
        }
        usleep(20000);
    }
    rc = 0;
out_free:
    free(buf);
    free(depth);
    free(bgr);
    return rc;
}

/* subflood: an XSUB's subscription messages (0x01 + topic) to a PUB. */
static int sub_flood(void *s, const struct opts *o, long *sent)
{
    char topic[32];
    for (long i = 0; i < o->count; i++) {
        int n = snprintf(topic, sizeof topic, "%ctopic-%ld", 1, i);
        if (zmq_send(s, topic, (size_t)n, 0) >= 0)
            (*sent)++;
    }
    uint64_t end = ms_now() + (uint64_t)o->ms;
    while (ms_now() < end) {
        /* read what the PUB sends, so nothing backs up on our side */
        char b[64];
        if (zmq_recv(s, b, sizeof b, ZMQ_DONTWAIT) < 0)
            usleep(10000);
    }
    return 0;
}

int main(int argc, char **argv)
{
    struct opts o;
    int rc = parse(argc, argv, &o);
    if (rc)
        return rc;
    bool flood = strcmp(o.kind, "subflood") == 0;
    struct rtp_diag d = {{0}};
    void *ctx = zmq_ctx_new();
    void *s = zmq_socket(ctx, flood ? ZMQ_XSUB : ZMQ_PUSH);
    bool oneshot = strcmp(o.kind, "framelet") == 0 || strcmp(o.kind, "frame") == 0;
    int linger = oneshot ? o.ms : 0; /* one-shot kinds: --ms to deliver */
    long sent = 0;
    zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    if (!o.nokey && rtp_curve_apply(ctx, s, o.ep, false, &d) != 0) {
        fprintf(stderr, "net-inject: %s\n", d.msg);
        rc = 1;
        goto out;
    }
    if (zmq_connect(s, o.ep) != 0) {
        fprintf(stderr, "net-inject: %s: %s\n", o.ep, zmq_strerror(errno));
        rc = 1;
        goto out;
    }
    rc = flood ? sub_flood(s, &o, &sent) : push_msgs(s, &o, &sent);
    printf("net-inject: %ld %s queued to %s (%s%s)\n", sent,
           flood                          ? "subscriptions"
           : strcmp(o.kind, "frame") == 0 ? "frames"
                                          : "framelets",
           o.ep, o.kind, o.nokey ? ", no key" : "");
out:
    zmq_close(s);
    zmq_ctx_term(ctx);
    return rc;
}
