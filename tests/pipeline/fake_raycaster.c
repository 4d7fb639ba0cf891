/* fake-raycaster: a stand-in for rtp-raycaster in the pipeline tests. Speaks
 * the raycaster's protocol and renders two nested analytic spheres exactly
 * (ray/sphere roots, docs/CONVENTIONS.md rays, brick ownership and n-th hit
 * rules), so tiles, bricks and one rank must give identical frames. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "proto/net.h"

struct fake {
    int rank;
    const char *framereq, *framelet, *ctl;
    float spacing[3];
    int delay_ms;
    void *sub, *push, *ctlsock;
    struct rtp_buf buf;
    struct rtp_ctl me;
    uint8_t *bgr;
    float *depth, *curv;
    size_t cap;
    struct rtp_answered answered; /* framelets sent, by frame id */
};

struct sphere {
    double c[3], r;
};

static void scene(const struct rtp_frame_req *q, const float sp[3], struct sphere s[2])
{
    double h = 1e30, c[3];
    for (int i = 0; i < 3; i++) {
        double lo = q->region_origin[i] * (double)sp[i];
        double ext = q->region_size[i] * (double)sp[i];
        c[i] = lo + ext / 2;
        if (ext / 2 < h)
            h = ext / 2;
    }
    for (int i = 0; i < 3; i++) {
        s[0].c[i] = c[i];
        s[1].c[i] = c[i];
    }
    s[0].r = 0.8 * h;
    s[1].c[0] += 0.2 * h;
    s[1].r = 0.4 * h;
}

struct hit {
    double t;
    int s;
};

/* Renders the pixels of rect (x, y, w, h) into the framelet planes. */
static void render(struct fake *f, const struct rtp_frame_req *q, const uint32_t *box, uint32_t x0,
                   uint32_t y0, uint32_t w, uint32_t h, uint32_t nl)
{
    struct sphere sph[2];
    scene(q, f->spacing, sph);
    double e[3] = {q->eye[0], q->eye[1], q->eye[2]};
    double fw[3], r[3], u[3], up[3] = {q->up[0], q->up[1], q->up[2]};
    for (int i = 0; i < 3; i++)
        fw[i] = q->center[i] - e[i];
    double l = sqrt(fw[0] * fw[0] + fw[1] * fw[1] + fw[2] * fw[2]);
    for (int i = 0; i < 3; i++)
        fw[i] /= l;
    r[0] = fw[1] * up[2] - fw[2] * up[1];
    r[1] = fw[2] * up[0] - fw[0] * up[2];
    r[2] = fw[0] * up[1] - fw[1] * up[0];
    l = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    for (int i = 0; i < 3; i++)
        r[i] /= l;
    u[0] = r[1] * fw[2] - r[2] * fw[1];
    u[1] = r[2] * fw[0] - r[0] * fw[2];
    u[2] = r[0] * fw[1] - r[1] * fw[0];
    double a = tan(q->fov_deg * M_PI / 360.0);
    double W = q->width, H = q->height;
    size_t lpx = (size_t)w * h;
    for (uint32_t py = y0; py < y0 + h; py++) {
        for (uint32_t px = x0; px < x0 + w; px++) {
            double sx = (2 * (px + 0.5) / W - 1) * (W / H) * a;
            double sy = (1 - 2 * (py + 0.5) / H) * a;
            double d[3];
            for (int i = 0; i < 3; i++)
                d[i] = fw[i] + sx * r[i] + sy * u[i];
            l = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            for (int i = 0; i < 3; i++)
                d[i] /= l;
            /* region slab test */
            double tin = 0, tout = INFINITY;
            for (int i = 0; i < 3; i++) {
                double lo = q->region_origin[i] * (double)f->spacing[i];
                double hi = (q->region_origin[i] + q->region_size[i]) * (double)f->spacing[i];
                double t1 = (lo - e[i]) / d[i], t2 = (hi - e[i]) / d[i];
                if (t1 > t2) {
                    double t = t1;
                    t1 = t2;
                    t2 = t;
                }
                if (t1 > tin)
                    tin = t1;
                if (t2 < tout)
                    tout = t2;
            }
            struct hit hits[2];
            int nh = 0;
            for (int k = 0; k < 2 && tout > tin; k++) {
                double oc[3] = {e[0] - sph[k].c[0], e[1] - sph[k].c[1], e[2] - sph[k].c[2]};
                double b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
                double cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - sph[k].r * sph[k].r;
                double disc = b * b - cc;
                if (disc <= 0)
                    continue;
                double t = -b - sqrt(disc);
                if (t < tin || t >= tout)
                    continue;
                if (box) { /* object space: owned when the hit is in the brick */
                    bool in = true;
                    for (int i = 0; i < 3 && in; i++) {
                        double v = (e[i] + t * d[i]) / f->spacing[i];
                        double lo = box[i], hi = box[i] + box[3 + i];
                        bool far = box[i] + box[3 + i] == q->region_origin[i] + q->region_size[i];
                        in = v >= lo && (v < hi || (far && v <= hi));
                    }
                    if (!in)
                        continue;
                }
                hits[nh].t = t;
                hits[nh].s = k;
                nh++;
            }
            if (nh == 2 && hits[1].t < hits[0].t) {
                struct hit t = hits[0];
                hits[0] = hits[1];
                hits[1] = t;
            }
            size_t i = (size_t)(py - y0) * w + (px - x0);
            for (uint32_t layer = 0; layer < nl; layer++) {
                int want = box ? (int)layer : (int)q->nth - 1;
                size_t o = layer * lpx + i;
                if (want >= nh) {
                    f->depth[o] = INFINITY;
                    memset(f->bgr + 3 * o, 0, 3);
                    f->curv[2 * o] = f->curv[2 * o + 1] = 0;
                    continue;
                }
                const struct hit *ht = &hits[want];
                const struct sphere *s = &sph[ht->s];
                double c[3];
                for (int k = 0; k < 3; k++)
                    c[k] = 0.5 * (e[k] + ht->t * d[k] - s->c[k]) / s->r + 0.5;
                f->depth[o] = (float)ht->t;
                f->bgr[3 * o] = (uint8_t)lround(255 * fmin(fmax(c[2], 0), 1));
                f->bgr[3 * o + 1] = (uint8_t)lround(255 * fmin(fmax(c[1], 0), 1));
                f->bgr[3 * o + 2] = (uint8_t)lround(255 * fmin(fmax(c[0], 0), 1));
                f->curv[2 * o] = f->curv[2 * o + 1] = (float)(1.0 / s->r);
            }
        }
    }
}

static int on_req(struct fake *f, const struct rtp_frame_req *q)
{
    const struct rtp_assign *as = NULL;
    /* as rtp-raycaster: a request published again is answered once */
    if (!(q->flags & RTP_FRAME_AGAIN) && rtp_answered_has(&f->answered, q->frame_id))
        return 0;
    for (uint32_t i = 0; i < q->nassign; i++)
        if (q->assign[i].rank == (uint32_t)f->rank)
            as = &q->assign[i];
    if (!as)
        return 0;
    uint64_t t0 = rtp_now_us();
    bool obj = q->decomp == RTP_DECOMP_OBJECT;
    uint32_t x = obj ? 0 : as->box[0], y = obj ? 0 : as->box[1];
    uint32_t w = obj ? q->width : as->box[2], h = obj ? q->height : as->box[3];
    uint32_t nl = obj ? q->nth : 1;
    size_t need = (size_t)w * h * nl;
    if (need > f->cap) {
        f->bgr = realloc(f->bgr, need * 3);
        f->depth = realloc(f->depth, need * 4);
        f->curv = realloc(f->curv, need * 8);
        if (!f->bgr || !f->depth || !f->curv) {
            fprintf(stderr, "fake-raycaster: no memory\n");
            return -1;
        }
        f->cap = need;
    }
    render(f, q, obj ? as->box : NULL, x, y, w, h, nl);
    if (f->delay_ms) {
        struct timespec ts = {f->delay_ms / 1000, (long)(f->delay_ms % 1000) * 1000000L};
        nanosleep(&ts, NULL);
    }
    struct rtp_msg m;
    memset(&m, 0, sizeof m);
    m.type = RTP_MSG_FRAMELET;
    struct rtp_framelet *fl = &m.u.framelet;
    fl->frame_id = q->frame_id;
    fl->rank = (uint32_t)f->rank;
    fl->decomp = q->decomp;
    fl->nlayers = (uint8_t)nl;
    fl->has_curv = q->shade == RTP_SHADE_CURV_RAW;
    fl->width = q->width;
    fl->height = q->height;
    fl->x = x;
    fl->y = y;
    fl->w = w;
    fl->h = h;
    fl->render_ms = (float)(rtp_now_us() - t0) / 1000.0f;
    fl->bgr = f->bgr;
    fl->depth = (const uint8_t *)f->depth;
    fl->curv = fl->has_curv ? (const uint8_t *)f->curv : NULL;
    struct rtp_diag d = {{0}};
    if (rtp_net_send(f->push, &m, &f->buf, 0, &d))
        fprintf(stderr, "fake-raycaster %d: send: %s\n", f->rank, d.msg);
    else
        rtp_answered_add(&f->answered, q->frame_id);
    return 0;
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"rank", required_argument, NULL, 'r'},     {"framereq", required_argument, NULL, 'q'},
        {"framelet", required_argument, NULL, 'f'}, {"ctl", required_argument, NULL, 'c'},
        {"loader", required_argument, NULL, 'l'},   {"spacing", required_argument, NULL, 's'},
        {"delay-ms", required_argument, NULL, 'd'}, {NULL, 0, NULL, 0},
    };
    struct fake f;
    memset(&f, 0, sizeof f);
    f.spacing[0] = f.spacing[1] = f.spacing[2] = 1;
    int c;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case 'r':
            f.rank = atoi(optarg);
            break;
        case 'q':
            f.framereq = optarg;
            break;
        case 'f':
            f.framelet = optarg;
            break;
        case 'c':
            f.ctl = optarg;
            break;
        case 'l':
            break;
        case 's':
            if (rtp_parse_vec3(optarg, f.spacing)) {
                fprintf(stderr, "fake-raycaster: --spacing %s: want X,Y,Z\n", optarg);
                return 2;
            }
            break;
        case 'd':
            f.delay_ms = atoi(optarg);
            break;
        default:
            return 2;
        }
    }
    if (!f.framereq || !f.framelet || !f.ctl) {
        fprintf(stderr, "usage: fake-raycaster --rank N --framereq EP --framelet EP "
                        "--ctl EP [--loader EP] [--spacing X,Y,Z] [--delay-ms MS]\n");
        return 2;
    }
    f.me.role = RTP_ROLE_RAYCASTER;
    f.me.rank = (uint32_t)f.rank;
    rtp_net_install_signals();
    struct rtp_diag d = {{0}};
    int rc = 1;
    void *ctx = zmq_ctx_new();
    struct rtp_sock_opts im = {0};
    im.immediate = true;
    f.sub = rtp_net_socket(ctx, ZMQ_SUB, f.framereq, false, NULL, &d);
    struct rtp_sock_opts push_opts = {.heartbeat_ms = -1}; /* as rtp-raycaster's */
    f.push = f.sub ? rtp_net_socket(ctx, ZMQ_PUSH, f.framelet, false, &push_opts, &d) : NULL;
    f.ctlsock = f.push ? rtp_net_socket(ctx, ZMQ_PUSH, f.ctl, false, &im, &d) : NULL;
    if (!f.ctlsock) {
        fprintf(stderr, "fake-raycaster: %s\n", d.msg);
        goto out;
    }
    uint64_t next_hb = 0;
    while (!rtp_net_stop) {
        uint64_t now = rtp_now_us();
        if (now >= next_hb) {
            if (f.me.hello)
                rtp_net_ctl_send(f.ctlsock, &f.me, RTP_MSG_HEARTBEAT, 0, "fake-raycaster", NULL);
            next_hb = now + RTP_HEARTBEAT_MS * 1000u;
        }
        zmq_msg_t zm;
        struct rtp_msg m;
        zmq_msg_init(&zm);
        int r = rtp_net_recv(f.sub, &zm, &m, 100, &d);
        if (r == 0) {
            if (!f.me.hello)
                rtp_net_ctl_send(f.ctlsock, &f.me, RTP_MSG_HELLO, 0, "fake-raycaster", NULL);
            if (m.type == RTP_MSG_FRAME_REQ && on_req(&f, &m.u.frame_req) < 0) {
                zmq_msg_close(&zm);
                goto out;
            }
        } else if (r != RTP_ETIMEOUT && r != RTP_EINTR) {
            fprintf(stderr, "fake-raycaster: bad message: %s\n", d.msg);
        }
        zmq_msg_close(&zm);
    }
    rtp_net_ctl_send(f.ctlsock, &f.me, RTP_MSG_BYE, 0, "fake-raycaster", NULL);
    rc = 0;
out:
    rtp_net_close(&f.ctlsock);
    rtp_net_close(&f.push);
    rtp_net_close(&f.sub);
    rtp_net_ctx_term(&ctx);
    rtp_buf_free(&f.buf);
    rtp_buf_free(&f.me.buf);
    free(f.bgr);
    free(f.depth);
    free(f.curv);
    return rc;
}
