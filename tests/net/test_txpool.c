/* test-net-txpool: FRAMEs sent through a struct rtp_txpool over ipc://
 * (libzmq sends the pool's buffers without a copy) arrive whole and in
 * order; a buffer serves again once libzmq let it go; with the peer not
 * reading (inproc://, where a queued message is the buffer itself), at
 * most RTP_TXPOOL_N are busy and rtp_net_send_pooled copies the rest; a
 * pool freed while libzmq still holds its buffers leaves them intact
 * until they are read (the sanitizer run checks the frees). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <zmq.h>

#include "proto/net.h"
#include "tests/tap.h"

enum { W = 64, H = 48 };

/* A FRAME of frame id `id`, its planes filled from id. */
static void frame_of(uint64_t id, uint8_t *bgr, float *depth, struct rtp_msg *m)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_FRAME;
    struct rtp_frame *f = &m->u.frame;
    f->frame_id = id;
    f->width = W;
    f->height = H;
    for (size_t i = 0; i < (size_t)W * H * 3; i++)
        bgr[i] = (uint8_t)(i * 7 + id);
    for (size_t i = 0; i < (size_t)W * H; i++)
        depth[i] = (float)(i + id);
    f->bgr = bgr;
    f->depth = (const uint8_t *)depth;
}

/* Receives one FRAME (within 2 s) and checks it is frame id, intact. */
static bool recv_frame(void *pull, uint64_t id)
{
    zmq_msg_t zm;
    struct rtp_msg m;
    struct rtp_diag d = {{0}};
    uint8_t bgr[W * H * 3];
    float depth[W * H];
    struct rtp_msg want;
    frame_of(id, bgr, depth, &want);
    zmq_msg_init(&zm);
    bool ok = rtp_net_recv(pull, &zm, &m, 2000, &d) == 0 && m.type == RTP_MSG_FRAME &&
              m.u.frame.frame_id == id && m.u.frame.width == W && m.u.frame.height == H &&
              !memcmp(m.u.frame.bgr, bgr, sizeof bgr) &&
              !memcmp(m.u.frame.depth, depth, sizeof depth);
    if (!ok)
        fprintf(stderr, "# frame %llu: %s\n", (unsigned long long)id, d.msg);
    zmq_msg_close(&zm);
    return ok;
}

int main(void)
{
    char ep[64];
    snprintf(ep, sizeof ep, "ipc:///tmp/rtp-txpool-%d", (int)getpid());
    struct rtp_diag d = {{0}};
    void *ctx = zmq_ctx_new();
    void *pull = rtp_net_socket(ctx, ZMQ_PULL, ep, true, NULL, &d);
    void *push = rtp_net_socket(ctx, ZMQ_PUSH, ep, false, NULL, &d);
    if (!pull || !push) {
        tap_ok(false, "sockets on %s: %s", ep, d.msg);
        return tap_done();
    }
    static uint8_t bgr[W * H * 3];
    static float depth[W * H];
    struct rtp_msg m;
    struct rtp_txpool pool = {0};
    struct rtp_buf buf = {0};

    /* one at a time: each arrives, and the same buffer serves the next */
    bool all = true;
    for (uint64_t id = 1; id <= 20; id++) {
        frame_of(id, bgr, depth, &m);
        all &= rtp_net_send_pooled(push, &m, &pool, &buf, 0, &d) == 0 && recv_frame(pull, id);
    }
    tap_ok(all, "20 FRAMEs sent through the pool one at a time arrive whole, in order");
    int made = 0;
    for (int i = 0; i < RTP_TXPOOL_N; i++)
        made += pool.slot[i] != NULL;
    usleep(100 * 1000); /* the I/O thread lets the last one go */
    struct rtp_txslot *s;
    uint8_t *p = rtp_txpool_get(&pool, 16, &s);
    tap_ok(p != NULL && made <= 2 && buf.cap == 0,
           "... through %d pool buffer(s), none copied, and one is free again after", made);
    if (p)
        rtp_txslot_put(s);

    /* the peer stops reading: over inproc:// a message is the buffer until
     * the peer has read it, so the pool's buffers fill up, then copies */
    rtp_net_close(&push);
    rtp_net_close(&pull);
    snprintf(ep, sizeof ep, "inproc://txpool");
    pull = rtp_net_socket(ctx, ZMQ_PULL, ep, true, NULL, &d);
    push = rtp_net_socket(ctx, ZMQ_PUSH, ep, false, NULL, &d);
    if (!pull || !push) {
        tap_ok(false, "sockets on %s: %s", ep, d.msg);
        return tap_done();
    }
    int busy = 0, sent = 0;
    for (uint64_t id = 100; id < 100 + 2 * RTP_TXPOOL_N + 4; id++) {
        frame_of(id, bgr, depth, &m);
        if (rtp_net_send_pooled(push, &m, &pool, &buf, ZMQ_DONTWAIT, &d) != 0)
            break;
        sent++;
    }
    for (int i = 0; i < RTP_TXPOOL_N; i++) {
        struct rtp_txslot *t;
        uint8_t *q = rtp_txpool_get(&pool, 16, &t);
        if (!q)
            busy++;
        else
            rtp_txslot_put(t);
    }
    tap_ok(sent > RTP_TXPOOL_N && busy == RTP_TXPOOL_N && buf.cap > 0,
           "a peer not reading: %d sent before the queue filled, all %d pool buffers busy, "
           "the rest copied (%zu bytes)",
           sent, busy, buf.cap);
    /* the pool goes while libzmq still holds its buffers: they stay whole
     * until received */
    rtp_txpool_free(&pool);
    all = true;
    for (int k = 0; k < sent; k++)
        all &= recv_frame(pull, 100 + (uint64_t)k);
    tap_ok(all, "the pool freed with its buffers queued: all %d arrive whole, in order", sent);

    rtp_buf_free(&buf);
    rtp_net_close(&push);
    rtp_net_close(&pull);
    zmq_ctx_term(ctx);
    return tap_done();
}
