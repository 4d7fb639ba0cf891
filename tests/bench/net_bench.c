/* bench-net: FRAMELET throughput over tcp loopback, plain and with CURVE
 * (proto/curve), from N sender threads (each its own context and I/O
 * thread, like N raycaster processes) into one PULL that decodes every
 * message as the compositor does. Prints one key=value line per mode. */
#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>
#include <zmq.h>

#include "proto/curve.h"
#include "proto/net.h"

struct sender {
    pthread_t thread;
    char ep[128];
    const uint8_t *msg;
    size_t len;
    long count;
    int rc;
};

/* Senders keep their connection until the receiver is done, so that any
 * disconnect the monitor sees during a run is a dropped connection. */
static atomic_int receiver_done;

static double now_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static void set_opts(void *s)
{
    int hwm = 8, linger = 100, hb = 250, hbt = 1000;
    int64_t maxmsg = (int64_t)RTP_MSG_SIZE_MAX;
    zmq_setsockopt(s, ZMQ_SNDHWM, &hwm, sizeof hwm);
    zmq_setsockopt(s, ZMQ_RCVHWM, &hwm, sizeof hwm);
    zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    zmq_setsockopt(s, ZMQ_MAXMSGSIZE, &maxmsg, sizeof maxmsg);
    if (getenv("BENCH_NET_NO_HEARTBEAT"))
        return;
    zmq_setsockopt(s, ZMQ_HEARTBEAT_IVL, &hb, sizeof hb);
    zmq_setsockopt(s, ZMQ_HEARTBEAT_TIMEOUT, &hbt, sizeof hbt);
}

static void *send_main(void *arg)
{
    struct sender *sd = arg;
    struct rtp_diag d = {{0}};
    void *ctx = zmq_ctx_new();
    void *s = zmq_socket(ctx, ZMQ_PUSH);
    set_opts(s);
    int linger = -1; /* deliver all queued framelets before closing */
    zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    sd->rc = rtp_curve_apply(ctx, s, sd->ep, false, &d);
    if (sd->rc || zmq_connect(s, sd->ep) != 0) {
        fprintf(stderr, "bench-net: sender %s: %s\n", sd->ep,
                d.msg[0] ? d.msg : zmq_strerror(errno));
        sd->rc = sd->rc ? sd->rc : RTP_EZMQ;
        goto out;
    }
    for (long i = 0; i < sd->count; i++)
        if (zmq_send(s, sd->msg, sd->len, 0) < 0) {
            sd->rc = RTP_EZMQ;
            break;
        }
    while (!atomic_load(&receiver_done))
        usleep(5000);
out:
    zmq_close(s);
    zmq_ctx_term(ctx);
    return NULL;
}

/* One run: nranks senders of `count` framelets each; returns GB/s. */
static int run(const char *mode, int nranks, const uint8_t *msg, size_t len, long count,
               double *gbps, double *frame_ms, long *lost)
{
    struct rtp_diag d = {{0}};
    void *ctx = zmq_ctx_new();
    const char *io = getenv("BENCH_NET_IO_THREADS"); /* receiver's I/O threads */
    if (io && atoi(io) > 0)
        zmq_ctx_set(ctx, ZMQ_IO_THREADS, atoi(io));
    void *s = zmq_socket(ctx, ZMQ_PULL);
    int rc = 0;
    set_opts(s);
    if ((rc = rtp_curve_apply(ctx, s, "tcp://127.0.0.1:*", true, &d)) ||
        zmq_bind(s, "tcp://127.0.0.1:*") != 0) {
        fprintf(stderr, "bench-net: %s: bind: %s\n", mode, d.msg[0] ? d.msg : zmq_strerror(errno));
        rc = rc ? rc : RTP_EZMQ;
        goto out;
    }
    char ep[128];
    size_t n = sizeof ep;
    zmq_getsockopt(s, ZMQ_LAST_ENDPOINT, ep, &n);
    zmq_socket_monitor(s, "inproc://bench-net-mon", ZMQ_EVENT_DISCONNECTED);
    void *mon = zmq_socket(ctx, ZMQ_PAIR);
    zmq_connect(mon, "inproc://bench-net-mon");
    struct sender sd[64];
    atomic_store(&receiver_done, 0);
    for (int i = 0; i < nranks; i++) {
        memset(&sd[i], 0, sizeof sd[i]);
        snprintf(sd[i].ep, sizeof sd[i].ep, "%s", ep);
        sd[i].msg = msg;
        sd[i].len = len;
        sd[i].count = count;
        pthread_create(&sd[i].thread, NULL, send_main, &sd[i]);
    }
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    long got = 0, want = count * nranks;
    double t0 = 0, t1 = 0;
    int tmo = 3000;
    zmq_setsockopt(s, ZMQ_RCVTIMEO, &tmo, sizeof tmo);
    while (got < want) {
        if (zmq_msg_recv(&zm, s, 0) < 0) {
            /* a connection dropped (heartbeat timeout under backpressure,
             * libzmq 4.3.4) loses what was in flight: count it */
            fprintf(stderr, "bench-net: %s: received %ld of %ld (%s): %ld lost\n", mode, got, want,
                    zmq_strerror(errno), want - got);
            if (got < 2)
                rc = RTP_ETIMEOUT;
            break;
        }
        struct rtp_msg m;
        if (rtp_msg_decode(zmq_msg_data(&zm), zmq_msg_size(&zm), &m, &d) != 0) {
            fprintf(stderr, "bench-net: %s: decode: %s\n", mode, d.msg);
            rc = RTP_EFORMAT;
            break;
        }
        t1 = now_s();
        if (got == 0)
            t0 = t1; /* the first message pays the handshake */
        got++;
    }
    double dt = t1 - t0;
    *lost = want - got;
    int drops = 0;
    uint8_t ev[64];
    while (zmq_recv(mon, ev, sizeof ev, ZMQ_DONTWAIT) >= 0) {
        int more = 0;
        size_t msz = sizeof more;
        zmq_getsockopt(mon, ZMQ_RCVMORE, &more, &msz);
        drops += !more; /* event frame + endpoint frame per event */
    }
    atomic_store(&receiver_done, 1);
    if (drops)
        fprintf(stderr, "bench-net: %s: %d connection(s) dropped during the run\n", mode, drops);
    zmq_socket_monitor(s, NULL, 0);
    zmq_close(mon);
    zmq_msg_close(&zm);
    for (int i = 0; i < nranks; i++)
        pthread_join(sd[i].thread, NULL);
    if (!rc && got > 1) {
        *gbps = (double)(got - 1) * (double)len / dt / 1e9;
        *frame_ms = dt / ((double)(got - 1) / nranks) * 1e3;
    }
out:
    zmq_close(s);
    rtp_curve_shutdown(ctx);
    zmq_ctx_term(ctx);
    return rc;
}

int main(int argc, char **argv)
{
    uint32_t w = 512, h = 512;
    int nranks = 4;
    double seconds = 1.5;
    int object = 0;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--size") == 0 && i + 1 < argc) {
            uint32_t d2[2];
            if (rtp_parse_dims2(argv[++i], d2) == 0) {
                w = d2[0];
                h = d2[1];
            }
        } else if (strcmp(argv[i], "--ranks") == 0 && i + 1 < argc) {
            nranks = atoi(argv[++i]);
        } else if (strcmp(argv[i], "--seconds") == 0 && i + 1 < argc) {
            seconds = atof(argv[++i]);
        } else if (strcmp(argv[i], "--object") == 0) {
            object = 1;
        } else {
            fprintf(stderr, "usage: bench-net [--size WxH] [--ranks N] [--seconds S] [--object]\n");
            return 2;
        }
    }
    if (nranks < 1 || nranks > 64 || w < 4 || h < 4 || seconds <= 0) {
        fprintf(stderr, "bench-net: bad --ranks/--size/--seconds\n");
        return 2;
    }
    /* screen space: a tile of h/nranks rows; object space: the whole image */
    struct rtp_msg m;
    memset(&m, 0, sizeof m);
    m.type = RTP_MSG_FRAMELET;
    struct rtp_framelet *f = &m.u.framelet;
    f->frame_id = 1;
    f->decomp = object ? RTP_DECOMP_OBJECT : RTP_DECOMP_SCREEN;
    f->nlayers = 1;
    f->width = w;
    f->height = h;
    f->w = w;
    f->h = object ? h : h / (uint32_t)nranks;
    size_t px = (size_t)f->w * f->h;
    uint8_t *bgr = calloc(px, 3);
    float *depth = calloc(px, sizeof(float));
    size_t cap = rtp_msg_encoded_size(&m) + 64;
    uint8_t *buf = malloc(cap);
    int status = 0;
    char dir[] = "/tmp/rtp-bench-net.XXXXXX";
    char keys[64];
    if (!bgr || !depth || !buf) {
        status = 1;
        goto out_free;
    }
    for (size_t i = 0; i < px; i++) {
        bgr[3 * i] = (uint8_t)(i * 7);
        bgr[3 * i + 1] = (uint8_t)(i >> 3);
        bgr[3 * i + 2] = (uint8_t)(i * 13);
        depth[i] = (float)(i % 977) * 0.25f;
    }
    f->bgr = bgr;
    f->depth = (const uint8_t *)depth;
    size_t len = 0;
    struct rtp_diag d = {{0}};
    if (rtp_msg_encode(&m, buf, cap, &len, &d) != 0) {
        fprintf(stderr, "bench-net: encode: %s\n", d.msg);
        status = 1;
        goto out_free;
    }
    if (!mkdtemp(dir)) {
        perror(dir);
        status = 1;
        goto out_free;
    }
    snprintf(keys, sizeof keys, "%s/keys", dir);
    if (rtp_curve_keygen(keys, nranks, false, &d) != 0) {
        fprintf(stderr, "bench-net: %s\n", d.msg);
        status = 1;
        goto out_rm;
    }
    for (int pass = 0; pass < 2; pass++) {
        const char *mode = pass ? "curve" : "plain";
        if (pass) {
            setenv("RTP_CURVE_DIR", keys, 1);
            unsetenv("RTP_INSECURE");
        } else {
            unsetenv("RTP_CURVE_DIR");
            setenv("RTP_INSECURE", "1", 1);
        }
        /* calibrate: 20 messages per rank, then aim at `seconds` */
        double gbps = 0, fms = 0;
        long lost = 0;
        if (run(mode, nranks, buf, len, 20, &gbps, &fms, &lost) != 0) {
            status = 1;
            continue;
        }
        long count = (long)(seconds * gbps * 1e9 / (double)len / nranks);
        if (count < 20)
            count = 20;
        if (run(mode, nranks, buf, len, count, &gbps, &fms, &lost) != 0) {
            status = 1;
            continue;
        }
        printf("mode=%s decomp=%s size=%ux%u ranks=%d framelet_bytes=%zu frame_bytes=%zu "
               "messages=%ld lost=%ld gbps=%.3f frame_ms=%.3f\n",
               mode, object ? "object" : "screen", w, h, nranks, len, len * (size_t)nranks,
               count * nranks, lost, gbps, fms);
        fflush(stdout);
    }
out_rm:;
    char cmd[128];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
    if (system(cmd) != 0)
        status = 1;
out_free:
    free(bgr);
    free(depth);
    free(buf);
    return status;
}
