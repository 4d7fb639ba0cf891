/* tools/record/common: socket specs and the tolerant comparison of
 * messages shared by rtp-record and rtp-replay. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tools/record/tool.h"

static const struct {
    const char *name;
    int type;
} sock_types[] = {
    {"pub", ZMQ_PUB},   {"sub", ZMQ_SUB}, {"push", ZMQ_PUSH},
    {"pull", ZMQ_PULL}, {"req", ZMQ_REQ}, {"rep", ZMQ_REP},
};

int rtp_tool_parse_sock(const char *spec, struct rtp_tool_sock *out, struct rtp_diag *diag)
{
    memset(out, 0, sizeof *out);
    const char *eq = strchr(spec, '=');
    const char *c1 = eq ? strchr(eq + 1, ',') : NULL;
    const char *c2 = c1 ? strchr(c1 + 1, ',') : NULL;
    if (!eq || !c1 || !c2)
        return rtp_diag_set(diag, RTP_EINVAL,
                            "socket '%s': expected name=type,bind|connect,endpoint", spec);
    size_t nl = (size_t)(eq - spec);
    if (nl == 0 || nl > RTP_REC_CHANNEL_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "socket '%s': name must have 1..%d bytes", spec,
                            RTP_REC_CHANNEL_MAX);
    memcpy(out->name, spec, nl);
    size_t tl = (size_t)(c1 - eq - 1);
    out->type = -1;
    for (size_t i = 0; i < sizeof sock_types / sizeof sock_types[0]; i++)
        if (strlen(sock_types[i].name) == tl && strncmp(eq + 1, sock_types[i].name, tl) == 0)
            out->type = sock_types[i].type;
    if (out->type < 0)
        return rtp_diag_set(diag, RTP_EINVAL,
                            "socket '%s': type '%.*s' is not pub, sub, push, pull, req or rep",
                            spec, (int)tl, eq + 1);
    size_t ml = (size_t)(c2 - c1 - 1);
    if (ml == 4 && strncmp(c1 + 1, "bind", 4) == 0)
        out->bind = true;
    else if (!(ml == 7 && strncmp(c1 + 1, "connect", 7) == 0))
        return rtp_diag_set(diag, RTP_EINVAL, "socket '%s': '%.*s' is not bind or connect", spec,
                            (int)ml, c1 + 1);
    if (strlen(c2 + 1) == 0 || strlen(c2 + 1) >= sizeof out->endpoint)
        return rtp_diag_set(diag, RTP_EINVAL, "socket '%s': bad endpoint", spec);
    strcpy(out->endpoint, c2 + 1);
    return 0;
}

int rtp_tool_parse_tolerance(const char *s, struct rtp_tolerance *out, struct rtp_diag *diag)
{
    memset(out, 0, sizeof *out);
    char buf[256];
    if (strlen(s) >= sizeof buf)
        return rtp_diag_set(diag, RTP_EINVAL, "tolerance '%s' is too long", s);
    strcpy(buf, s);
    for (char *save = NULL, *kv = strtok_r(buf, ",", &save); kv; kv = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(kv, '=');
        char *end = NULL;
        double v = eq ? strtod(eq + 1, &end) : 0;
        if (!eq || end == eq + 1 || *end || !isfinite(v) || v < 0)
            return rtp_diag_set(diag, RTP_EINVAL, "tolerance '%s': bad item '%s'", s, kv);
        *eq = '\0';
        if (strcmp(kv, "color") == 0)
            out->color = (int)v;
        else if (strcmp(kv, "depth") == 0)
            out->depth = v;
        else if (strcmp(kv, "curv") == 0)
            out->curv = v;
        else if (strcmp(kv, "frac") == 0)
            out->frac = v;
        else
            return rtp_diag_set(diag, RTP_EINVAL,
                                "tolerance '%s': key '%s' is not color, depth, curv or frac", s,
                                kv);
    }
    return 0;
}

static bool close_float(float a, float b, double tol)
{
    if (isinf(a) || isinf(b) || isnan(a) || isnan(b))
        return (isinf(a) && isinf(b) && (a > 0) == (b > 0)) || (isnan(a) && isnan(b));
    return fabs((double)a - b) <= tol * fmax(1.0, fabs((double)a));
}

/* Compares pixel arrays of n pixels (layers included). */
static int compare_pixels(const char *what, size_t n, const uint8_t *bgr_a, const uint8_t *bgr_b,
                          const uint8_t *dep_a, const uint8_t *dep_b, const uint8_t *curv_a,
                          const uint8_t *curv_b, const struct rtp_tolerance *tol,
                          struct rtp_diag *diag)
{
    size_t bad = 0, first = (size_t)-1;
    int max_color = 0;
    double max_depth = 0;
    for (size_t i = 0; i < n; i++) {
        bool ok = true;
        for (int c = 0; c < 3; c++) {
            int d = abs((int)bgr_a[i * 3 + c] - (int)bgr_b[i * 3 + c]);
            if (d > max_color)
                max_color = d;
            if (d > tol->color)
                ok = false;
        }
        float da, db;
        memcpy(&da, dep_a + i * 4, 4);
        memcpy(&db, dep_b + i * 4, 4);
        if (!close_float(da, db, tol->depth))
            ok = false;
        else if (isfinite(da) && fabs((double)da - db) > max_depth)
            max_depth = fabs((double)da - db);
        if (curv_a) {
            for (int k = 0; k < 2; k++) {
                float ka, kb;
                memcpy(&ka, curv_a + i * 8 + (size_t)k * 4, 4);
                memcpy(&kb, curv_b + i * 8 + (size_t)k * 4, 4);
                if (!close_float(ka, kb, tol->curv))
                    ok = false;
            }
        }
        if (!ok) {
            if (first == (size_t)-1)
                first = i;
            bad++;
        }
    }
    if ((double)bad > tol->frac * (double)n)
        return rtp_diag_set(diag, RTP_ERANGE,
                            "%s: %zu of %zu pixels differ (first at pixel %zu; max colour "
                            "difference %d, max depth difference %g)",
                            what, bad, n, first, max_color, max_depth);
    rtp_diag_set(diag, 0,
                 "%s: %zu of %zu pixels beyond tolerance; max colour difference %d, "
                 "max depth difference %g",
                 what, bad, n, max_color, max_depth);
    return 0;
}

/* Which surface each of n hits is of (FRAMELET surf planes): within frac,
 * like the pixels. Returns 0 or RTP_ERANGE. */
static int compare_surf(size_t n, const uint8_t *a, const uint8_t *b,
                        const struct rtp_tolerance *tol, struct rtp_diag *diag)
{
    size_t bad = 0;
    for (size_t i = 0; i < n; i++)
        bad += a[i] != b[i];
    if ((double)bad > tol->frac * (double)n)
        return rtp_diag_set(diag, RTP_ERANGE, "FRAMELET: surf plane differs at %zu of %zu hits",
                            bad, n);
    return 0;
}

/* A FRAMELET's planes over a rectangle that holds its own. */
struct planes {
    uint8_t *bgr, *dep, *curv, *surf;
};

static void planes_free(struct planes *p)
{
    free(p->bgr);
    free(p->dep);
    free(p->curv);
    free(p->surf);
}

/* f's planes over the rectangle ux, uy, uw x uh (which holds f's): its own
 * pixels copied in, the others without a hit (depth +inf, black, curvature
 * 0, RTP_SURF_NONE), as docs/PROTOCOL.md has the pixels outside an
 * object-space framelet's rectangle. Returns 0 or RTP_ENOMEM. */
static int planes_widen(const struct rtp_framelet *f, uint32_t ux, uint32_t uy, uint32_t uw,
                        uint32_t uh, struct planes *p)
{
    size_t n = (size_t)uw * uh * f->nlayers, fn = (size_t)f->w * f->h;
    p->bgr = calloc(n, 3);
    p->dep = malloc(n * 4);
    p->curv = calloc(n, 8);
    p->surf = malloc(n);
    if (!p->bgr || !p->dep || !p->curv || !p->surf)
        return RTP_ENOMEM;
    const float inf = INFINITY;
    for (size_t i = 0; i < n; i++)
        memcpy(p->dep + 4 * i, &inf, 4);
    memset(p->surf, RTP_SURF_NONE, n);
    for (uint32_t l = 0; l < f->nlayers; l++)
        for (uint32_t j = 0; j < f->h; j++) {
            size_t src = l * fn + (size_t)j * f->w;
            size_t dst = (size_t)l * uw * uh + (size_t)(f->y - uy + j) * uw + (f->x - ux);
            memcpy(p->bgr + 3 * dst, f->bgr + 3 * src, (size_t)f->w * 3);
            memcpy(p->dep + 4 * dst, f->depth + 4 * src, (size_t)f->w * 4);
            if (f->has_curv)
                memcpy(p->curv + 8 * dst, f->curv + 8 * src, (size_t)f->w * 8);
            if (f->has_surf)
                memcpy(p->surf + dst, f->surf + src, f->w);
        }
    return 0;
}

/* Two object-space FRAMELETs of one frame with different rectangles
 * (docs/PROTOCOL.md: any rectangle, no hit outside it; a raycaster may cut
 * its brick's footprint tighter than the recording's): compared over the
 * union of the two, as compare_pixels does. */
static int compare_widened(const struct rtp_framelet *x, const struct rtp_framelet *y,
                           const struct rtp_tolerance *tol, struct rtp_diag *diag)
{
    const struct rtp_framelet *f[2] = {x, y};
    uint32_t x0 = UINT32_MAX, y0 = UINT32_MAX, x1 = 0, y1 = 0;
    for (int k = 0; k < 2; k++)
        if (f[k]->w && f[k]->h) {
            x0 = f[k]->x < x0 ? f[k]->x : x0;
            y0 = f[k]->y < y0 ? f[k]->y : y0;
            x1 = f[k]->x + f[k]->w > x1 ? f[k]->x + f[k]->w : x1;
            y1 = f[k]->y + f[k]->h > y1 ? f[k]->y + f[k]->h : y1;
        }
    if (x0 == UINT32_MAX)
        return rtp_diag_set(diag, 0, "FRAMELET: both without pixels");
    struct planes a = {0}, b = {0};
    int rc = RTP_ENOMEM;
    if (planes_widen(x, x0, y0, x1 - x0, y1 - y0, &a) ||
        planes_widen(y, x0, y0, x1 - x0, y1 - y0, &b)) {
        rtp_diag_set(diag, rc, "FRAMELET: out of memory for a %ux%u comparison", x1 - x0, y1 - y0);
        goto out;
    }
    size_t n = (size_t)(x1 - x0) * (y1 - y0) * x->nlayers;
    if (!(x->has_surf && (rc = compare_surf(n, a.surf, b.surf, tol, diag))))
        rc = compare_pixels("FRAMELET", n, a.bgr, b.bgr, a.dep, b.dep, x->has_curv ? a.curv : NULL,
                            b.curv, tol, diag);
out:
    planes_free(&a);
    planes_free(&b);
    return rc;
}

#define DIFFER(field)                                                                              \
    return rtp_diag_set(diag, RTP_ERANGE, "%s: field %s differs", rtp_msg_type_name(a.type), field)

int rtp_tool_compare(const uint8_t *want, size_t want_len, const uint8_t *got, size_t got_len,
                     const struct rtp_tolerance *tol, struct rtp_diag *diag)
{
    static struct rtp_msg a, b; /* large: keep them off the stack */
    struct rtp_diag d2;
    int rc = rtp_msg_decode(want, want_len, &a, &d2);
    if (rc)
        return rtp_diag_set(diag, rc, "recorded message does not decode: %s", d2.msg);
    rc = rtp_msg_decode(got, got_len, &b, &d2);
    if (rc)
        return rtp_diag_set(diag, rc, "received message does not decode: %s", d2.msg);
    if (a.type != b.type)
        return rtp_diag_set(diag, RTP_ERANGE, "expected %s, received %s", rtp_msg_type_name(a.type),
                            rtp_msg_type_name(b.type));
    switch (a.type) {
    case RTP_MSG_FRAMELET: {
        const struct rtp_framelet *x = &a.u.framelet, *y = &b.u.framelet;
        if (x->frame_id != y->frame_id)
            DIFFER("frame_id");
        if (x->rank != y->rank)
            DIFFER("rank");
        if (x->decomp != y->decomp || x->nlayers != y->nlayers || x->has_curv != y->has_curv)
            DIFFER("decomp/nlayers/has_curv");
        bool same_rect = x->x == y->x && x->y == y->y && x->w == y->w && x->h == y->h;
        if (x->width != y->width || x->height != y->height ||
            (!same_rect && x->decomp != RTP_DECOMP_OBJECT))
            DIFFER("geometry");
        if (x->has_surf != y->has_surf)
            DIFFER("has_surf");
        if (!same_rect)
            return compare_widened(x, y, tol, diag);
        if (x->has_surf &&
            (rc = compare_surf((size_t)x->w * x->h * x->nlayers, x->surf, y->surf, tol, diag)))
            return rc;
        return compare_pixels("FRAMELET", (size_t)x->w * x->h * x->nlayers, x->bgr, y->bgr,
                              x->depth, y->depth, x->has_curv ? x->curv : NULL, y->curv, tol, diag);
    }
    case RTP_MSG_FRAME: {
        const struct rtp_frame *x = &a.u.frame, *y = &b.u.frame;
        if (x->frame_id != y->frame_id)
            DIFFER("frame_id");
        if (x->width != y->width || x->height != y->height || x->has_curv != y->has_curv)
            DIFFER("geometry");
        if (x->flags != y->flags)
            DIFFER("flags");
        if (x->nranks != y->nranks)
            DIFFER("nranks");
        for (uint32_t i = 0; i < x->nranks; i++)
            if (x->ranks[i].rank != y->ranks[i].rank)
                DIFFER("ranks");
        if (x->nmissing != y->nmissing ||
            memcmp(x->missing, y->missing, x->nmissing * sizeof x->missing[0]) != 0)
            DIFFER("missing");
        return compare_pixels("FRAME", (size_t)x->width * x->height, x->bgr, y->bgr, x->depth,
                              y->depth, x->has_curv ? x->curv : NULL, y->curv, tol, diag);
    }
    case RTP_MSG_HELLO:
    case RTP_MSG_BYE:
        if (a.u.hello.role != b.u.hello.role || a.u.hello.rank != b.u.hello.rank)
            DIFFER("role/rank");
        return rtp_diag_set(diag, 0, "%s matches", rtp_msg_type_name(a.type));
    case RTP_MSG_HEARTBEAT:
        if (a.u.heartbeat.role != b.u.heartbeat.role || a.u.heartbeat.rank != b.u.heartbeat.rank)
            DIFFER("role/rank");
        return rtp_diag_set(diag, 0, "HEARTBEAT matches");
    case RTP_MSG_BRICK:
        /* The segment name and generation belong to one loader run. */
        if (a.u.brick.xfer == RTP_XFER_SHM) {
            strcpy(a.u.brick.shm_name, b.u.brick.shm_name);
            a.u.brick.generation = b.u.brick.generation;
        }
        break;
    default:
        break;
    }
    if (a.type == RTP_MSG_BRICK) {
        const struct rtp_brick *x = &a.u.brick, *y = &b.u.brick;
        if (x->req_id != y->req_id || x->xfer != y->xfer || x->type != y->type ||
            memcmp(x->origin, y->origin, sizeof x->origin) != 0 ||
            memcmp(x->size, y->size, sizeof x->size) != 0 ||
            memcmp(x->inner_origin, y->inner_origin, sizeof x->inner_origin) != 0 ||
            memcmp(x->inner_size, y->inner_size, sizeof x->inner_size) != 0)
            DIFFER("box");
        if (x->xfer == RTP_XFER_SHM && (x->offset != y->offset || x->stride_y != y->stride_y ||
                                        x->stride_z != y->stride_z || x->shm_size != y->shm_size))
            DIFFER("shm layout");
        if (x->xfer == RTP_XFER_INLINE &&
            (x->nbytes != y->nbytes || memcmp(x->voxels, y->voxels, x->nbytes) != 0))
            DIFFER("voxels");
        return rtp_diag_set(diag, 0, "BRICK matches");
    }
    if (a.type == RTP_MSG_VOLUME_INFO) {
        /* The source path may differ between machines; all else must not. */
        strcpy(a.u.volume_info.source, b.u.volume_info.source);
    }
    if (a.type == RTP_MSG_ERROR) {
        if (a.u.error.code != b.u.error.code || strcmp(a.u.error.text, b.u.error.text) != 0)
            return rtp_diag_set(
                diag, RTP_ERANGE, "ERROR differs: expected %d \"%s\", got %d \"%s\"",
                (int)a.u.error.code, a.u.error.text, (int)b.u.error.code, b.u.error.text);
        return rtp_diag_set(diag, 0, "ERROR matches");
    }
    /* Everything else must match byte for byte after normalisation. */
    static uint8_t ea[1 << 16], eb[1 << 16];
    size_t la = 0, lb = 0;
    if (rtp_msg_encode(&a, ea, sizeof ea, &la, NULL) ||
        rtp_msg_encode(&b, eb, sizeof eb, &lb, NULL))
        return rtp_diag_set(diag, RTP_EINVAL, "%s: too large to compare",
                            rtp_msg_type_name(a.type));
    if (la != lb || memcmp(ea, eb, la) != 0)
        return rtp_diag_set(diag, RTP_ERANGE, "%s differs from the recording",
                            rtp_msg_type_name(a.type));
    return rtp_diag_set(diag, 0, "%s matches", rtp_msg_type_name(a.type));
}
