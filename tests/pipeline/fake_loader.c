/* fake-loader: a stand-in for rtp-loader in the pipeline tests. Answers
 * VOLUME_INFO_REQ with a made-up volume of the given sizes and spacing, and
 * says HELLO/HEARTBEAT/BYE on ctl. Serves no bricks. */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/net.h"

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"bind", required_argument, NULL, 'b'},    {"ctl", required_argument, NULL, 'c'},
        {"sizes", required_argument, NULL, 'z'},   {"spacing", required_argument, NULL, 'p'},
        {"session", required_argument, NULL, 'S'}, {NULL, 0, NULL, 0},
    };
    const char *bind = NULL, *ctl = NULL;
    uint32_t sizes[3] = {64, 64, 64}, expected[3];
    float spacing[3] = {1, 1, 1};
    bool have_exp = false;
    int c;
    while ((c = getopt_long(argc, argv, "s:q:", opts, NULL)) != -1) {
        switch (c) {
        case 'b':
            bind = optarg;
            break;
        case 'c':
            ctl = optarg;
            break;
        case 'z':
            if (rtp_parse_dims3(optarg, sizes))
                return 2;
            break;
        case 's':
            if (rtp_parse_dims3(optarg, expected))
                return 2;
            have_exp = true;
            break;
        case 'q': /* accepted like rtp-loader's, ignored */
        case 'S':
            break;
        case 'p':
            if (rtp_parse_vec3(optarg, spacing))
                return 2;
            break;
        default:
            return 2;
        }
    }
    if (!bind) {
        fprintf(stderr, "usage: fake-loader --bind EP [--ctl EP] [--sizes XxYxZ] "
                        "[-s XxYxZ] [--spacing X,Y,Z]\n");
        return 2;
    }
    for (int i = 0; i < 3; i++)
        if (!have_exp || expected[i] > sizes[i])
            expected[i] = sizes[i];
    rtp_net_install_signals();
    struct rtp_diag d = {{0}};
    struct rtp_buf buf = {0};
    struct rtp_ctl me = {.role = RTP_ROLE_LOADER};
    int rc = 1;
    void *ctx = zmq_ctx_new();
    struct rtp_sock_opts im = {0};
    im.immediate = true;
    void *rep = rtp_net_socket(ctx, ZMQ_REP, bind, true, NULL, &d);
    void *cs = NULL;
    if (!rep)
        goto out;
    if (ctl && !(cs = rtp_net_socket(ctx, ZMQ_PUSH, ctl, false, &im, &d)))
        goto out;
    uint8_t hist[256 * 4];
    for (uint32_t i = 0; i < 256; i++) {
        uint32_t v = i < 40 ? 1000 : (i > 150 && i < 200 ? 500 : 10);
        memcpy(hist + 4 * i, &v, 4);
    }
    struct rtp_msg m;
    uint64_t next_hb = 0;
    while (!rtp_net_stop) {
        if (cs && rtp_now_us() >= next_hb) {
            rtp_net_ctl_send(cs, &me, me.hello ? RTP_MSG_HEARTBEAT : RTP_MSG_HELLO, 0,
                             "fake-loader", &d);
            next_hb = rtp_now_us() + RTP_HEARTBEAT_MS * 1000u;
        }
        zmq_msg_t zm;
        zmq_msg_init(&zm);
        int r = rtp_net_recv(rep, &zm, &m, 100, &d);
        if (r == RTP_ETIMEOUT || r == RTP_EINTR) {
            zmq_msg_close(&zm);
            continue;
        }
        struct rtp_msg out;
        memset(&out, 0, sizeof out);
        if (r == 0 && m.type == RTP_MSG_VOLUME_INFO_REQ) {
            struct rtp_volume_info *vi = &out.u.volume_info;
            out.type = RTP_MSG_VOLUME_INFO;
            vi->req_id = m.u.volume_info_req.req_id;
            snprintf(vi->source, sizeof vi->source, "fake");
            snprintf(vi->format, sizeof vi->format, "fake");
            memcpy(vi->sizes, sizes, sizeof sizes);
            memcpy(vi->expected, expected, sizeof expected);
            vi->orig_type = vi->served_type = RTP_VOXEL_U8;
            vi->orig_bits = vi->served_bits = 8;
            memcpy(vi->spacing, spacing, sizeof spacing);
            vi->range[0] = 0;
            vi->range[1] = 255;
            vi->scale = 1;
            vi->offset = 0;
            vi->nbins = 256;
            vi->hist_lo = 0;
            vi->hist_hi = 255;
            vi->hist = hist;
        } else {
            out.type = RTP_MSG_ERROR;
            out.u.error.code = RTP_EUNSUP;
            out.u.error.role = RTP_ROLE_LOADER;
            snprintf(out.u.error.text, sizeof out.u.error.text,
                     "fake-loader answers VOLUME_INFO_REQ only");
        }
        zmq_msg_close(&zm);
        if (rtp_net_send(rep, &out, &buf, 0, &d))
            fprintf(stderr, "fake-loader: send: %s\n", d.msg);
    }
    if (cs)
        rtp_net_ctl_send(cs, &me, RTP_MSG_BYE, 0, "stopped", &d);
    rc = 0;
out:
    if (rc)
        fprintf(stderr, "fake-loader: %s\n", d.msg);
    rtp_net_close(&cs);
    rtp_net_close(&rep);
    rtp_net_ctx_term(&ctx);
    rtp_buf_free(&buf);
    rtp_buf_free(&me.buf);
    return rc;
}
