/* rtp-record: captures the messages an endpoint sends into a .rtprec file,
 * each with the channel it arrived on and its time, for replay tests. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/proto.h"
#include "tools/record/tool.h"

static void usage(FILE *f)
{
    fprintf(f, "usage: rtp-record --out FILE --socket NAME=TYPE,bind|connect,ENDPOINT ...\n"
               "                  [--count N] [--duration-ms MS] [--dir in|out]\n"
               "Records every message received on the given sockets (type sub or pull,\n"
               "or rep: each request is answered with nothing and recorded) until N\n"
               "messages, MS milliseconds, or SIGINT/SIGTERM; the file appears whole on\n"
               "exit (written to FILE.tmp, then renamed). --dir says how replay treats the\n"
               "entries: out (default: expectations, what the endpoint sent) or in\n"
               "(stimuli to play into an endpoint).\n");
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"out", required_argument, 0, 'o'},
        {"socket", required_argument, 0, 's'},
        {"count", required_argument, 0, 'n'},
        {"duration-ms", required_argument, 0, 'd'},
        {"dir", required_argument, 0, 'D'},
        {"help", no_argument, 0, 'h'},
        {0, 0, 0, 0},
    };
    struct rtp_tool_sock socks[RTP_TOOL_SOCKETS_MAX];
    int nsocks = 0;
    const char *out = NULL;
    uint32_t count = 0, duration = 0;
    enum rtp_rec_dir dir = RTP_REC_DIR_OUT;
    struct rtp_diag diag = {""};
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'o':
            out = optarg;
            break;
        case 's':
            if (nsocks == RTP_TOOL_SOCKETS_MAX) {
                fprintf(stderr, "rtp-record: at most %d sockets\n", RTP_TOOL_SOCKETS_MAX);
                return 2;
            }
            if (rtp_tool_parse_sock(optarg, &socks[nsocks], &diag)) {
                fprintf(stderr, "rtp-record: --socket: %s\n", diag.msg);
                return 2;
            }
            nsocks++;
            break;
        case 'n':
            if (rtp_parse_u32(optarg, 1, INT32_MAX, &count)) {
                fprintf(stderr, "rtp-record: --count '%s' is not a positive number\n", optarg);
                return 2;
            }
            break;
        case 'd':
            if (rtp_parse_u32(optarg, 1, INT32_MAX, &duration)) {
                fprintf(stderr, "rtp-record: --duration-ms '%s' is not positive\n", optarg);
                return 2;
            }
            break;
        case 'D':
            dir = rtp_rec_dir_parse(optarg);
            if (dir == RTP_REC_DIR_UNKNOWN) {
                fprintf(stderr, "rtp-record: --dir '%s' is not in or out\n", optarg);
                return 2;
            }
            break;
        case 'h':
            usage(stdout);
            return 0;
        default:
            usage(stderr);
            return 2;
        }
    }
    if (!out || nsocks == 0 || optind != argc) {
        fprintf(stderr, "rtp-record: need --out and at least one --socket\n");
        usage(stderr);
        return 2;
    }
    rtp_net_install_signals();
    int rc = 1;
    void *ctx = zmq_ctx_new();
    struct rtp_rec_writer *w = NULL;
    for (int i = 0; i < nsocks; i++) {
        if (socks[i].type != ZMQ_SUB && socks[i].type != ZMQ_PULL && socks[i].type != ZMQ_REP) {
            fprintf(stderr, "rtp-record: socket %s: only sub, pull and rep can record\n",
                    socks[i].name);
            goto out_close;
        }
        struct rtp_sock_opts o = {.hwm = 1000};
        socks[i].sock =
            rtp_net_socket(ctx, socks[i].type, socks[i].endpoint, socks[i].bind, &o, &diag);
        if (!socks[i].sock) {
            fprintf(stderr, "rtp-record: socket %s: %s\n", socks[i].name, diag.msg);
            goto out_close;
        }
    }
    w = rtp_rec_create(out, &diag);
    if (!w) {
        fprintf(stderr, "rtp-record: %s\n", diag.msg);
        goto out_close;
    }
    uint64_t t0 = rtp_now_us();
    long got = 0;
    zmq_pollitem_t items[RTP_TOOL_SOCKETS_MAX];
    for (int i = 0; i < nsocks; i++)
        items[i] = (zmq_pollitem_t){.socket = socks[i].sock, .events = ZMQ_POLLIN};
    zmq_msg_t zm;
    zmq_msg_init(&zm);
    while (!rtp_net_stop && (!count || got < count) &&
           (!duration || rtp_now_us() - t0 < (uint64_t)duration * 1000)) {
        if (zmq_poll(items, nsocks, 50) <= 0)
            continue;
        for (int i = 0; i < nsocks; i++) {
            if (!(items[i].revents & ZMQ_POLLIN))
                continue;
            if (zmq_msg_recv(&zm, socks[i].sock, ZMQ_DONTWAIT) < 0)
                continue;
            const uint8_t *data = zmq_msg_data(&zm);
            size_t len = zmq_msg_size(&zm);
            static struct rtp_msg m;
            if (rtp_msg_decode(data, len, &m, &diag))
                fprintf(stderr, "rtp-record: %s: recording a message that does not decode: %s\n",
                        socks[i].name, diag.msg);
            if (rtp_rec_write(w, rtp_now_us() - t0, dir, socks[i].name, data, len, &diag)) {
                fprintf(stderr, "rtp-record: %s\n", diag.msg);
                zmq_msg_close(&zm);
                rtp_rec_abort(&w);
                goto out_close;
            }
            if (socks[i].type == ZMQ_REP)
                zmq_send(socks[i].sock, "", 0, 0);
            got++;
        }
    }
    zmq_msg_close(&zm);
    if (rtp_rec_close(&w, &diag)) {
        fprintf(stderr, "rtp-record: %s\n", diag.msg);
        goto out_close;
    }
    fprintf(stderr, "rtp-record: %ld messages in %s\n", got, out);
    rc = 0;
out_close:
    for (int i = 0; i < nsocks; i++)
        rtp_net_close(&socks[i].sock);
    rtp_net_ctx_term(&ctx);
    return rc;
}
