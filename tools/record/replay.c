/* rtp-replay: plays the stimuli of a .rtprec file into an endpoint and, with
 * --check, compares the endpoint's replies with the recorded expectations
 * within a tolerance, printing one "ok"/"not ok" line per expectation. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "proto/proto.h"
#include "tools/record/tool.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: rtp-replay --play FILE --socket NAME=TYPE,bind|connect,ENDPOINT ...\n"
               "                  [--check] [--tolerance color=N,depth=D,curv=C,frac=F]\n"
               "                  [--timeout-ms MS] [--await-hello N --hello-channel NAME]\n"
               "                  [--realtime] [--save FILE]\n"
               "       rtp-replay --list FILE\n"
               "Entries recorded as 'in' are sent on the socket named by their channel;\n"
               "entries recorded as 'out' are expectations: with --check the next message\n"
               "on that channel (heartbeats skipped) must match within the tolerance\n"
               "(timing fields never count). Entries on channels without a socket are\n"
               "skipped. --await-hello N publishes HEARTBEATs on every pub socket until N\n"
               "HELLOs came on the hello channel (the stages' ready handshake). --save\n"
               "records what was sent and received, to make new expectations. --list\n"
               "prints one line per entry: index, time, direction, channel, message.\n"
               "Exit status: 0 all expectations met, 1 a mismatch or timeout, 2 bad usage.\n");
}

static struct rtp_tool_sock *find_sock(struct rtp_tool_sock *s, int n, const char *name)
{
    for (int i = 0; i < n; i++)
        if (strcmp(s[i].name, name) == 0)
            return &s[i];
    return NULL;
}

/* Receives the next non-heartbeat message (or a heartbeat when one is
 * expected) into zm within timeout_ms. */
static int recv_expected(void *sock, zmq_msg_t *zm, enum rtp_msg_type want, int timeout_ms)
{
    uint64_t end = rtp_now_us() + (uint64_t)timeout_ms * 1000;
    for (;;) {
        uint64_t now = rtp_now_us();
        if (now >= end || rtp_net_stop)
            return RTP_ETIMEOUT;
        zmq_pollitem_t it = {.socket = sock, .events = ZMQ_POLLIN};
        if (zmq_poll(&it, 1, (long)((end - now) / 1000) + 1) <= 0)
            continue;
        if (zmq_msg_recv(zm, sock, ZMQ_DONTWAIT) < 0)
            continue;
        enum rtp_msg_type t;
        if (rtp_msg_peek(zmq_msg_data(zm), zmq_msg_size(zm), &t, NULL, NULL) == 0 &&
            t == RTP_MSG_HEARTBEAT && want != RTP_MSG_HEARTBEAT)
            continue;
        return 0;
    }
}

static int await_hello(struct rtp_tool_sock *socks, int nsocks, const char *channel, int n,
                       int timeout_ms)
{
    struct rtp_tool_sock *h = find_sock(socks, nsocks, channel);
    if (!h) {
        fprintf(stderr, "rtp-replay: --hello-channel '%s' names no socket\n", channel);
        return RTP_EINVAL;
    }
    /* the first heartbeat's seq is 1, as it always was */
    struct rtp_ctl me = {.role = RTP_ROLE_TOOL, .seq = 1};
    struct rtp_msg hb;
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    int seen = 0, rc = 0;
    uint64_t end = rtp_now_us() + (uint64_t)timeout_ms * 1000;
    while (seen < n) {
        if (rtp_now_us() > end || rtp_net_stop) {
            fprintf(stderr, "rtp-replay: only %d of %d HELLOs within %d ms\n", seen, n, timeout_ms);
            rc = RTP_ETIMEOUT;
            break;
        }
        rtp_net_ctl_msg(&hb, &me, RTP_MSG_HEARTBEAT, 0, NULL);
        for (int i = 0; i < nsocks; i++)
            if (socks[i].type == ZMQ_PUB)
                rtp_net_send(socks[i].sock, &hb, &me.buf, ZMQ_DONTWAIT, NULL);
        struct rtp_msg m;
        while (rtp_net_recv(h->sock, &zm, &m, seen < n ? 100 : 0, NULL) == 0)
            if (m.type == RTP_MSG_HELLO && ++seen >= n)
                break;
    }
    zmq_msg_close(&zm);
    rtp_buf_free(&me.buf);
    return rc;
}

/* Prints one line per entry; a malformed message is named, not fatal. */
static int list_file(const char *path)
{
    struct rtp_diag diag = {""};
    struct rtp_rec_reader *r = rtp_rec_open(path, &diag);
    if (!r) {
        fprintf(stderr, "rtp-replay: %s\n", diag.msg);
        return 1;
    }
    static struct rtp_msg m;
    struct rtp_rec_entry e;
    int got, index = 0;
    while ((got = rtp_rec_read(r, &e, &diag)) == 1) {
        index++;
        printf("%d\t%.3f ms\t%s\t%s\t", index, (double)e.t_us / 1000.0, rtp_rec_dir_name(e.dir),
               e.channel);
        if (rtp_msg_decode(e.data, e.len, &m, &diag)) {
            printf("malformed (%s)\n", diag.msg);
            continue;
        }
        printf("%s %u bytes", rtp_msg_type_name(m.type), (unsigned)e.len);
        if (m.type == RTP_MSG_FRAME_REQ)
            printf(" frame %llu %ux%u %s nassign %u", (unsigned long long)m.u.frame_req.frame_id,
                   (unsigned)m.u.frame_req.width, (unsigned)m.u.frame_req.height,
                   rtp_decomp_name(m.u.frame_req.decomp), (unsigned)m.u.frame_req.nassign);
        else if (m.type == RTP_MSG_FRAMELET)
            printf(" frame %llu rank %u tile %u,%u %ux%u layers %u",
                   (unsigned long long)m.u.framelet.frame_id, (unsigned)m.u.framelet.rank,
                   (unsigned)m.u.framelet.x, (unsigned)m.u.framelet.y, (unsigned)m.u.framelet.w,
                   (unsigned)m.u.framelet.h, (unsigned)m.u.framelet.nlayers);
        else if (m.type == RTP_MSG_FRAME)
            printf(" frame %llu %ux%u%s missing %u", (unsigned long long)m.u.frame.frame_id,
                   (unsigned)m.u.frame.width, (unsigned)m.u.frame.height,
                   m.u.frame.flags & RTP_FRAME_DEGRADED ? " degraded" : "",
                   (unsigned)m.u.frame.nmissing);
        else if (m.type == RTP_MSG_ERROR)
            printf(" %d \"%s\"", (int)m.u.error.code, m.u.error.text);
        printf("\n");
    }
    rtp_rec_free(&r);
    if (got < 0) {
        fprintf(stderr, "rtp-replay: %s\n", diag.msg);
        return 1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"play", required_argument, 0, 'p'},
        {"socket", required_argument, 0, 's'},
        {"check", no_argument, 0, 'c'},
        {"tolerance", required_argument, 0, 't'},
        {"timeout-ms", required_argument, 0, 'T'},
        {"await-hello", required_argument, 0, 'a'},
        {"hello-channel", required_argument, 0, 'H'},
        {"realtime", no_argument, 0, 'r'},
        {"save", required_argument, 0, 'S'},
        {"help", no_argument, 0, 'h'},
        {"list", required_argument, 0, 'L'},
        {0, 0, 0, 0},
    };
    struct rtp_tool_sock socks[RTP_TOOL_SOCKETS_MAX];
    int nsocks = 0, await = 0;
    uint32_t timeout = 5000;
    bool check = false, realtime = false;
    const char *play = NULL, *save = NULL, *hello_channel = "ctl";
    struct rtp_tolerance tol = {0};
    struct rtp_diag diag = {""};
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'p':
            play = optarg;
            break;
        case 's':
            if (nsocks == RTP_TOOL_SOCKETS_MAX ||
                rtp_tool_parse_sock(optarg, &socks[nsocks], &diag)) {
                fprintf(stderr, "rtp-replay: --socket: %s\n",
                        nsocks == RTP_TOOL_SOCKETS_MAX ? "too many sockets" : diag.msg);
                return 2;
            }
            nsocks++;
            break;
        case 'c':
            check = true;
            break;
        case 't':
            if (rtp_tool_parse_tolerance(optarg, &tol, &diag)) {
                fprintf(stderr, "rtp-replay: --tolerance: %s\n", diag.msg);
                return 2;
            }
            break;
        case 'T':
            if (rtp_parse_u32(optarg, 1, INT32_MAX, &timeout)) {
                fprintf(stderr, "rtp-replay: --timeout-ms '%s' is not positive\n", optarg);
                return 2;
            }
            break;
        case 'a':
            await = atoi(optarg);
            if (await <= 0) {
                fprintf(stderr, "rtp-replay: --await-hello '%s' is not positive\n", optarg);
                return 2;
            }
            break;
        case 'H':
            hello_channel = optarg;
            break;
        case 'r':
            realtime = true;
            break;
        case 'S':
            save = optarg;
            break;
        case 'h':
            usage(stdout);
            return 0;
        case 'L':
            return list_file(optarg);
        default:
            usage(stderr);
            return 2;
        }
    }
    if (!play || nsocks == 0 || optind != argc) {
        fprintf(stderr, "rtp-replay: need --play and at least one --socket\n");
        usage(stderr);
        return 2;
    }
    rtp_net_install_signals();
    int rc = 1, failed = 0, checked = 0;
    void *ctx = zmq_ctx_new();
    struct rtp_rec_reader *r = NULL;
    struct rtp_rec_writer *w = NULL;
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    for (int i = 0; i < nsocks; i++) {
        struct rtp_sock_opts o = {.hwm = 1000};
        socks[i].sock =
            rtp_net_socket(ctx, socks[i].type, socks[i].endpoint, socks[i].bind, &o, &diag);
        if (!socks[i].sock) {
            fprintf(stderr, "rtp-replay: socket %s: %s\n", socks[i].name, diag.msg);
            goto out;
        }
    }
    r = rtp_rec_open(play, &diag);
    if (!r) {
        fprintf(stderr, "rtp-replay: %s\n", diag.msg);
        goto out;
    }
    if (save && !(w = rtp_rec_create(save, &diag))) {
        fprintf(stderr, "rtp-replay: %s\n", diag.msg);
        goto out;
    }
    if (await && await_hello(socks, nsocks, hello_channel, await, (int)timeout))
        goto out;
    uint64_t t0 = rtp_now_us();
    struct rtp_rec_entry e;
    int got, index = 0;
    while ((got = rtp_rec_read(r, &e, &diag)) == 1) {
        index++;
        struct rtp_tool_sock *s = find_sock(socks, nsocks, e.channel);
        if (!s)
            continue;
        enum rtp_msg_type type = RTP_MSG_UNKNOWN;
        rtp_msg_peek(e.data, e.len, &type, NULL, NULL);
        const char *tname = rtp_msg_type_name(type) ? rtp_msg_type_name(type) : "?";
        if (e.dir == RTP_REC_DIR_IN) {
            if (realtime) {
                uint64_t due = t0 + e.t_us, now = rtp_now_us();
                if (due > now) {
                    struct timespec ts = {(time_t)((due - now) / 1000000),
                                          (long)((due - now) % 1000000) * 1000};
                    nanosleep(&ts, NULL);
                }
            }
            if (rtp_net_send_bytes(s->sock, e.data, e.len, 0, &diag)) {
                fprintf(stderr, "rtp-replay: entry %d: send on %s: %s\n", index, e.channel,
                        diag.msg);
                goto out;
            }
            if (w)
                rtp_rec_write(w, rtp_now_us() - t0, RTP_REC_DIR_IN, e.channel, e.data, e.len, NULL);
            continue;
        }
        if (!check && !w)
            continue;
        if (recv_expected(s->sock, &zm, type, (int)timeout)) {
            printf("not ok - entry %d: no %s on %s within %u ms\n", index, tname, e.channel,
                   timeout);
            failed++;
            checked++;
            break;
        }
        if (w)
            rtp_rec_write(w, rtp_now_us() - t0, RTP_REC_DIR_OUT, e.channel, zmq_msg_data(&zm),
                          zmq_msg_size(&zm), NULL);
        if (check) {
            int cmp =
                rtp_tool_compare(e.data, e.len, zmq_msg_data(&zm), zmq_msg_size(&zm), &tol, &diag);
            printf("%s - entry %d: %s on %s: %s\n", cmp ? "not ok" : "ok", index, tname, e.channel,
                   diag.msg);
            failed += cmp != 0;
            checked++;
        }
    }
    if (got < 0) {
        printf("not ok - %s\n", diag.msg);
        failed++;
    }
    if (check && checked == 0) {
        printf("not ok - %s holds no expectation on the given sockets\n", play);
        failed++;
    }
    if (w && rtp_rec_close(&w, &diag)) {
        fprintf(stderr, "rtp-replay: %s\n", diag.msg);
        failed++;
    }
    rc = failed ? 1 : 0;
out:
    zmq_msg_close(&zm);
    rtp_rec_abort(&w);
    rtp_rec_free(&r);
    for (int i = 0; i < nsocks; i++)
        rtp_net_close(&socks[i].sock);
    rtp_net_ctx_term(&ctx);
    return rc;
}
