/* tests/gui/fake_pipeline: a stand-in for loader + raycasters + compositor
 * for rtp-viewer's GUI tests. Answers VOLUME_INFO, says HELLO/HEARTBEAT for
 * the compositor and every rank, and answers each FRAME_REQ (the newest
 * one, after --delay-ms) with a synthetic FRAME that depends on the camera,
 * isovalues, opacities, colours, region and shading, so a test sees the
 * picture change. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "proto/net.h"
#include "proto/proto.h"

struct fake {
    const char *loader_ep, *framereq_ep, *ctl_ep, *frame_ep;
    uint32_t nranks, delay_ms, sizes[3], expected[3];
    int missing;            /* rank reported missing in every frame, -1 none */
    const char *error_text; /* an ERROR on ctl after the first frame */
    bool bad_frame;         /* junk on the frame socket after the first frame */
};

static void usage(void)
{
    fputs("usage: fake_pipeline --loader EP --framereq EP --ctl EP --frame EP\n"
          "  [--ranks N] [--delay-ms MS] [--volume XxYxZ] [--expected XxYxZ]\n"
          "  [--missing RANK] [--error-text TEXT] [--bad-frame 1]\n",
          stderr);
}

static void render(const struct rtp_frame_req *q, uint8_t *bgr, float *depth)
{
    float e[3], d = 0.0f;
    for (int i = 0; i < 3; i++) {
        e[i] = q->eye[i] - q->center[i];
        d += e[i] * e[i];
    }
    d = sqrtf(d);
    float yaw = atan2f(e[0], -e[1]), pitch = asinf(e[2] / (d > 0 ? d : 1));
    float rad = 0.05f + 0.4f * fminf(fmaxf(q->surf[0].iso / 255.0f, 0.0f), 1.0f);
    float cx = 0.3f + 0.4f * (float)q->region_origin[0] / 64.0f;
    float cy = 0.3f + 0.4f * (float)q->region_origin[1] / 64.0f;
    for (uint32_t y = 0; y < q->height; y++)
        for (uint32_t x = 0; x < q->width; x++) {
            float u = ((float)x + 0.5f) / (float)q->width;
            float v = ((float)y + 0.5f) / (float)q->height;
            uint8_t *p = bgr + 3 * ((size_t)y * q->width + x);
            float du = u - cx, dv = v - cy;
            bool in = du * du + dv * dv < rad * rad;
            p[0] = (uint8_t)(127.5f + 127.0f * sinf(12.0f * u + 4.0f * yaw));
            p[1] = (uint8_t)(127.5f + 127.0f * sinf(12.0f * v + 4.0f * pitch + (float)q->shade));
            p[2] = in ? 255 : (uint8_t)(40 * (q->nth - 1) + 20 * q->decomp);
            /* surfaces after the first: discs of their colour over it, as
             * opaque as they are */
            for (uint32_t k = 1; k < q->nsurf && k < RTP_SURF_MAX; k++) {
                const struct rtp_surface *sf = &q->surf[k];
                float r = 0.05f + 0.4f * fminf(fmaxf(sf->iso / 255.0f, 0.0f), 1.0f);
                if (du * du + dv * dv >= r * r)
                    continue;
                for (int c = 0; c < 3; c++)
                    p[c] = (uint8_t)lroundf((1.0f - sf->opacity) * (float)p[c] +
                                            sf->opacity * 255.0f * sf->rgb[2 - c]);
                in = true;
            }
            depth[(size_t)y * q->width + x] = in ? d : INFINITY;
        }
}

static void say(void *ctl, struct rtp_buf *buf, enum rtp_msg_type type, const struct fake *f,
                uint64_t seq)
{
    struct rtp_msg m;
    struct rtp_diag diag;
    for (uint32_t r = 0; r <= f->nranks; r++) {
        struct rtp_ctl who = {
            .role = r < f->nranks ? RTP_ROLE_RAYCASTER : RTP_ROLE_COMPOSITOR,
            .rank = r < f->nranks ? r : 0,
            .seq = seq,
        };
        rtp_net_ctl_msg(&m, &who, type, 0, "fake_pipeline");
        rtp_net_send(ctl, &m, buf, ZMQ_DONTWAIT, &diag);
    }
}

static int answer_info(void *rep, const struct fake *f, struct rtp_buf *buf)
{
    zmq_msg_t zm;
    struct rtp_msg in, out;
    struct rtp_diag diag;
    uint8_t hist[16 * 4];
    int rc;
    zmq_msg_init(&zm);
    rc = rtp_net_recv(rep, &zm, &in, 0, &diag);
    zmq_msg_close(&zm);
    if (rc)
        return rc == RTP_ETIMEOUT ? 0 : rc;
    memset(&out, 0, sizeof out);
    out.type = RTP_MSG_VOLUME_INFO;
    struct rtp_volume_info *vi = &out.u.volume_info;
    vi->req_id = in.type == RTP_MSG_VOLUME_INFO_REQ ? in.u.volume_info_req.req_id : 0;
    snprintf(vi->source, sizeof vi->source, "fake");
    snprintf(vi->format, sizeof vi->format, "fake");
    memcpy(vi->sizes, f->sizes, sizeof vi->sizes);
    memcpy(vi->expected, f->expected, sizeof vi->expected);
    vi->orig_type = RTP_VOXEL_U16;
    vi->orig_bits = 16;
    vi->served_type = RTP_VOXEL_U8;
    vi->served_bits = 8;
    vi->spacing[0] = vi->spacing[1] = vi->spacing[2] = 1.0f;
    vi->range[0] = 0.0;
    vi->range[1] = 255.0;
    vi->scale = 1.0;
    vi->nbins = 16;
    vi->hist_lo = 0;
    vi->hist_hi = 255;
    for (int i = 0; i < 16; i++) {
        uint32_t c = (uint32_t)(i < 8 ? 1000 : 100);
        memcpy(hist + 4 * i, &c, 4);
    }
    vi->hist = hist;
    return rtp_net_send(rep, &out, buf, 0, &diag);
}

int main(int argc, char **argv)
{
    struct fake f = {NULL, NULL, NULL, NULL, 1, 0, {64, 64, 64}, {32, 32, 32}, -1, NULL, false};
    for (int i = 1; i + 1 < argc; i += 2) {
        const char *a = argv[i], *v = argv[i + 1];
        if (!strcmp(a, "--loader"))
            f.loader_ep = v;
        else if (!strcmp(a, "--framereq"))
            f.framereq_ep = v;
        else if (!strcmp(a, "--ctl"))
            f.ctl_ep = v;
        else if (!strcmp(a, "--frame"))
            f.frame_ep = v;
        else if (!strcmp(a, "--ranks"))
            f.nranks = (uint32_t)atoi(v);
        else if (!strcmp(a, "--delay-ms"))
            f.delay_ms = (uint32_t)atoi(v);
        else if (!strcmp(a, "--missing"))
            f.missing = atoi(v);
        else if (!strcmp(a, "--error-text"))
            f.error_text = v;
        else if (!strcmp(a, "--bad-frame") && !strcmp(v, "1"))
            f.bad_frame = true;
        else if (!strcmp(a, "--volume"))
            rtp_parse_dims3(v, f.sizes);
        else if (!strcmp(a, "--expected"))
            rtp_parse_dims3(v, f.expected);
        else {
            usage();
            return 2;
        }
    }
    if (!f.loader_ep || !f.framereq_ep || !f.ctl_ep || !f.frame_ep || !f.nranks) {
        usage();
        return 2;
    }
    rtp_net_install_signals();
    struct rtp_diag diag = {{0}};
    struct rtp_buf buf = {0}, fbuf = {0};
    struct rtp_sock_opts sub_o = {0};
    void *ctx = zmq_ctx_new();
    void *rep = rtp_net_socket(ctx, ZMQ_REP, f.loader_ep, true, NULL, &diag);
    void *sub = rep ? rtp_net_socket(ctx, ZMQ_SUB, f.framereq_ep, false, &sub_o, &diag) : NULL;
    void *ctl = sub ? rtp_net_socket(ctx, ZMQ_PUSH, f.ctl_ep, false, NULL, &diag) : NULL;
    void *out = ctl ? rtp_net_socket(ctx, ZMQ_PUSH, f.frame_ep, false, NULL, &diag) : NULL;
    int rc = 0;
    if (!out) {
        fprintf(stderr, "fake_pipeline: %s\n", diag.msg);
        rc = 1;
        goto out_close;
    }
    bool hello = false, pending = false;
    uint64_t seq = 0, next_hb = 0, due = 0;
    struct rtp_frame_req req;
    memset(&req, 0, sizeof req);
    uint8_t *bgr = NULL;
    float *depth = NULL;
    size_t cap = 0;
    while (!rtp_net_stop) {
        zmq_pollitem_t it[2] = {{rep, 0, ZMQ_POLLIN, 0}, {sub, 0, ZMQ_POLLIN, 0}};
        zmq_poll(it, 2, 20);
        uint64_t now = rtp_now_us();
        if (it[0].revents & ZMQ_POLLIN)
            answer_info(rep, &f, &buf);
        while (it[1].revents & ZMQ_POLLIN) {
            zmq_msg_t zm;
            struct rtp_msg m;
            zmq_msg_init(&zm);
            int r = rtp_net_recv(sub, &zm, &m, 0, &diag);
            if (r == 0) {
                if (!hello) {
                    say(ctl, &buf, RTP_MSG_HELLO, &f, 0);
                    hello = true;
                }
                if (m.type == RTP_MSG_FRAME_REQ) {
                    if (!pending)
                        due = now + (uint64_t)f.delay_ms * 1000u;
                    req = m.u.frame_req; /* the newest wins */
                    pending = true;
                }
            }
            zmq_msg_close(&zm);
            if (r == RTP_ETIMEOUT || r == RTP_EINTR)
                break;
        }
        if (hello && now >= next_hb) {
            say(ctl, &buf, RTP_MSG_HEARTBEAT, &f, seq++);
            next_hb = now + RTP_HEARTBEAT_MS * 1000u;
        }
        if (pending && now >= due) {
            size_t px = (size_t)req.width * req.height;
            if (px == 0) { /* the decoder refuses empty images; be safe */
                pending = false;
                continue;
            }
            if (px > cap || !bgr || !depth) {
                free(bgr);
                free(depth);
                bgr = malloc(px * 3);
                depth = malloc(px * sizeof *depth);
                cap = px;
                if (!bgr || !depth) {
                    rc = 1;
                    break;
                }
            }
            render(&req, bgr, depth);
            struct rtp_msg m;
            memset(&m, 0, sizeof m);
            m.type = RTP_MSG_FRAME;
            m.u.frame.frame_id = req.frame_id;
            m.u.frame.width = req.width;
            m.u.frame.height = req.height;
            m.u.frame.nranks = f.nranks;
            for (uint32_t r = 0; r < f.nranks; r++) {
                m.u.frame.ranks[r].rank = r;
                m.u.frame.ranks[r].render_ms = 1.0f;
            }
            if (f.missing >= 0) {
                m.u.frame.flags = RTP_FRAME_DEGRADED;
                m.u.frame.nmissing = 1;
                m.u.frame.missing[0] = (uint32_t)f.missing;
            }
            m.u.frame.bgr = bgr;
            m.u.frame.depth = (const uint8_t *)depth;
            if (rtp_net_send(out, &m, &fbuf, 0, &diag) != 0)
                fprintf(stderr, "fake_pipeline: frame %llu: %s\n", (unsigned long long)req.frame_id,
                        diag.msg);
            pending = false;
            if (f.bad_frame) { /* a forged header: FRAME type, length past the end */
                uint8_t junk[64];
                memset(junk, 0xA5, sizeof junk);
                uint32_t magic = RTP_MAGIC;
                memcpy(junk, &magic, 4);
                rtp_net_send_bytes(out, junk, sizeof junk, 0, &diag);
                f.bad_frame = false;
            }
            if (f.error_text) {
                struct rtp_ctl rank0 = {.role = RTP_ROLE_RAYCASTER};
                struct rtp_msg e;
                rtp_net_ctl_msg(&e, &rank0, RTP_MSG_ERROR, RTP_EGL, f.error_text);
                rtp_net_send(ctl, &e, &buf, 0, &diag);
                f.error_text = NULL;
            }
        }
    }
    if (hello)
        say(ctl, &buf, RTP_MSG_BYE, &f, 0);
    free(bgr);
    free(depth);
out_close:
    rtp_net_close(&out);
    rtp_net_close(&ctl);
    rtp_net_close(&sub);
    rtp_net_close(&rep);
    rtp_net_ctx_term(&ctx);
    rtp_buf_free(&buf);
    rtp_buf_free(&fbuf);
    return rc;
}
