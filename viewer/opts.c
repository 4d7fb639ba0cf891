/* viewer/opts: the flags rtp-snap and rtp-viewer share — endpoints, size,
 * field of view, region, isovalue, shading, decomposition, ranks, deadline,
 * handshake limit, frames in flight — parsed in one place, with one range
 * and one default each, and the first view both open on. */
#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "viewer/view.h"

enum {
    F_UNKNOWN = 0,
    F_PUB,
    F_FRAME_EP,
    F_CTL,
    F_LOADER,
    F_RAYCASTERS,
    F_DECOMP,
    F_SIZE,
    F_ISO,
    F_OPACITY,
    F_COLOR,
    F_NTH,
    F_SHADE,
    F_FILTER,
    F_STEP,
    F_FOV,
    F_REGION,
    F_REGION_SIZE,
    F_REGION_ORIGIN,
    F_EYE,
    F_CENTER,
    F_DEADLINE,
    F_TIMEOUT,
    F_IN_FLIGHT,
    F_MAX_MSG,
    F_BALANCE,
    F_VERBOSE,
    F_COUNT
};

static const struct rtp_view_flag shared[] = {
    {"--pub", NULL, true, F_PUB},
    {"--frame-ep", "--frames-ep", true, F_FRAME_EP},
    {"--ctl", NULL, true, F_CTL},
    {"--loader", NULL, true, F_LOADER},
    {"--raycasters", "-r", true, F_RAYCASTERS},
    {"--decomp", "-t", true, F_DECOMP},
    {"--size", "-w", true, F_SIZE},
    {"--iso", NULL, true, F_ISO},
    {"--opacity", NULL, true, F_OPACITY},
    {"--color", "--colour", true, F_COLOR},
    {"--nth", NULL, true, F_NTH},
    {"--shade", NULL, true, F_SHADE},
    {"--filter", NULL, true, F_FILTER},
    {"--step", NULL, true, F_STEP},
    {"--fov", NULL, true, F_FOV},
    {"--region", NULL, true, F_REGION},
    {"--region-size", "-s", true, F_REGION_SIZE},
    {"--region-origin", NULL, true, F_REGION_ORIGIN},
    {"--eye", NULL, true, F_EYE},
    {"--center", NULL, true, F_CENTER},
    {"--deadline-ms", NULL, true, F_DEADLINE},
    {"--timeout-ms", NULL, true, F_TIMEOUT},
    {"--in-flight", "--max-in-flight", true, F_IN_FLIGHT},
    {"--max-msg-mb", NULL, true, F_MAX_MSG},
    {"--balance", NULL, true, F_BALANCE},
    {"--verbose", "-v", false, F_VERBOSE},
};
#define NSHARED (sizeof shared / sizeof shared[0])

void rtp_view_opts_usage(FILE *f)
{
    fputs("endpoints (the viewer binds the first three, connects to the loader):\n"
          "  --pub EP               PUB for FRAME_REQs (raycasters, compositor)\n"
          "  --frame-ep EP          PULL for FRAMEs from the compositor\n"
          "                         (also --frames-ep)\n"
          "  --ctl EP               PULL for HELLO/HEARTBEAT/BYE/ERROR\n"
          "  --loader EP            the loader's REP (VOLUME_INFO)\n"
          "render state:\n"
          "  -r, --raycasters N     raycaster ranks 0..N-1, 1..256 (default 1)\n"
          "  -t, --decomp MODE      screen|object (default screen)\n"
          "  -w, --size WxH         image size, each 1..8192 (default 512x512)\n"
          "  --iso V[,V...]         isovalues in the data's units, one surface each,\n"
          "                         1..4 (default: one, Otsu's threshold of the\n"
          "                         loader's histogram)\n"
          "  --opacity A[,A...]     opacity per surface, each in [0, 1] (default 1\n"
          "                         for the first, 0.3 for the others)\n"
          "  --color RRGGBB[,...]   colour per surface, hex (also --colour; default\n"
          "                         e6ccb2 d1806e 739ed9 8ccc73)\n"
          "  --nth N                show the N-th intersection, 1..8 (default 1)\n"
          "  --shade MODE           phong normals depth curv-mean curv-gauss curv-2d\n"
          "                         curvature-raw (default phong)\n"
          "  --filter F             cubic|trilinear (default cubic)\n"
          "  --step S               march step in voxels, (0, 8] (default 0.5)\n"
          "  --fov DEG              vertical field of view, (0, 180) (default 45)\n"
          "  --region X,Y,Z,W,H,D   displayed region: origin and size in voxels\n"
          "  -s, --region-size XxYxZ  its size alone (default: the loader's\n"
          "                         expected sizes)\n"
          "  --region-origin X,Y,Z  its origin alone (default: centred in the volume)\n"
          "  --eye X,Y,Z            first eye position, world units (default: the\n"
          "                         driver's view framing the region)\n"
          "  --center X,Y,Z         orbit centre (default: the region's centre)\n"
          "  --deadline-ms MS       fixed compositor deadline, 1..600000 (default:\n"
          "                         adaptive, the driver's policy)\n"
          "pacing:\n",
          f);
    fprintf(f,
            "  --in-flight N          FRAME_REQs outstanding at most, 1..%d (also\n"
            "                         --max-in-flight; default %d)\n",
            RTP_VIEW_IN_FLIGHT_MAX, RTP_VIEW_IN_FLIGHT);
    fputs("  --timeout-ms MS        handshake limit, 1..3600000 (default 30000)\n"
          "  --max-msg-mb N         largest FRAME accepted, MiB, 1..4096 (default 256)\n"
          "  --balance on|off       kd tiles, and object space kd bricks cut along\n"
          "                         the views, sized from each rank's measured\n"
          "                         cost (on, default), or equal tiles and bricks\n"
          "  -v, --verbose          the driver's handshake lines on stderr\n",
          f);
}

static const struct rtp_view_flag *find(const struct rtp_view_flag *t, size_t n, const char *flag)
{
    for (size_t i = 0; i < n; i++)
        if (!strcmp(flag, t[i].name) || (t[i].alt && !strcmp(flag, t[i].alt)))
            return &t[i];
    return NULL;
}

bool rtp_view_opts_takes_value(const char *flag)
{
    const struct rtp_view_flag *f = find(shared, NSHARED, flag);
    return f && f->value;
}

static int bad(struct rtp_diag *diag, const char *flag, const char *val, const char *want)
{
    return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': want %s", flag, val, want);
}

/* n comma-separated non-negative integers, nothing else. */
static bool parse_uints(const char *s, unsigned n, uint32_t *out)
{
    const char *p = s;
    for (unsigned i = 0; i < n; i++) {
        char *end;
        if (*p < '0' || *p > '9')
            return false;
        errno = 0;
        unsigned long v = strtoul(p, &end, 10);
        if (errno || v > UINT32_MAX || *end != (i + 1 < n ? ',' : '\0'))
            return false;
        out[i] = (uint32_t)v;
        p = end + (i + 1 < n);
    }
    return true;
}

static enum rtp_shade parse_shade(const char *s)
{
    enum rtp_shade m = rtp_shade_parse(s);
    if (!m && strncmp(s, "curvature-", 10) == 0) {
        char buf[64];
        snprintf(buf, sizeof buf, "curv-%s", s + 10);
        m = rtp_shade_parse(buf);
    }
    return m;
}

/* Splits the comma list v (1..RTP_SURF_MAX non-empty entries) into ent[],
 * each at most cap-1 bytes. Returns the count or RTP_EINVAL with diag. */
static int split_list(const char *flag, const char *v, char ent[][32], struct rtp_diag *diag)
{
    uint32_t n = 0;
    const char *p = v;
    for (;;) {
        const char *e = strchr(p, ',');
        size_t len = e ? (size_t)(e - p) : strlen(p);
        if (n == RTP_SURF_MAX)
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': more than %d entries (one per surface)",
                                flag, v, RTP_SURF_MAX);
        if (len == 0 || len >= 32)
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': entry %u is %s", flag, v, n + 1,
                                len ? "too long" : "empty");
        memcpy(ent[n], p, len);
        ent[n][len] = '\0';
        n++;
        if (!e)
            break;
        p = e + 1;
    }
    return (int)n;
}

/* "RRGGBB" (or "#RRGGBB") into rgb in [0, 1]. */
static bool parse_hex_rgb(const char *s, float rgb[3])
{
    if (*s == '#')
        s++;
    if (strlen(s) != 6)
        return false;
    for (int i = 0; i < 6; i++)
        if (!strchr("0123456789abcdefABCDEF", s[i]))
            return false;
    unsigned long x = strtoul(s, NULL, 16);
    for (int c = 0; c < 3; c++)
        rgb[c] = (float)((x >> (16 - 8 * c)) & 0xffu) / 255.0f;
    return true;
}

/* --iso, --opacity, --color: a comma list, one entry per surface. */
static int set_surfaces(struct rtp_view_opts *o, int id, const char *flag, const char *v,
                        struct rtp_diag *diag)
{
    char ent[RTP_SURF_MAX][32];
    int n = split_list(flag, v, ent, diag);
    if (n < 0)
        return n;
    struct rtp_surface *s = o->view.surf;
    for (int i = 0; i < n; i++) {
        if (id == F_ISO &&
            rtp_parse_f32(ent[i], -INFINITY, INFINITY, RTP_OPEN_LO | RTP_OPEN_HI, &s[i].iso))
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': entry %d '%s' is not a finite number",
                                flag, v, i + 1, ent[i]);
        if (id == F_OPACITY && rtp_parse_f32(ent[i], 0, 1, 0, &s[i].opacity))
            return rtp_diag_set(diag, RTP_EINVAL, "%s '%s': entry %d '%s' not in [0, 1]", flag, v,
                                i + 1, ent[i]);
        if (id == F_COLOR && !parse_hex_rgb(ent[i], s[i].rgb))
            return rtp_diag_set(diag, RTP_EINVAL,
                                "%s '%s': entry %d '%s' is not a colour RRGGBB (hex)", flag, v,
                                i + 1, ent[i]);
    }
    if (id == F_ISO) {
        o->niso = (uint32_t)n;
        o->have_iso = true;
    } else if (id == F_OPACITY) {
        o->nopacity = (uint32_t)n;
    } else {
        o->ncolor = (uint32_t)n;
    }
    return 0;
}

static int set_one(struct rtp_view_opts *o, int id, const char *flag, const char *v,
                   struct rtp_diag *diag)
{
    struct rtp_view *w = &o->view;
    uint32_t u[6];
    assert(v || id == F_VERBOSE); /* every other shared flag takes a value */
    switch (id) {
    case F_PUB:
        o->drv.pub_ep = v;
        return 0;
    case F_FRAME_EP:
        if (!strstr(v, "://"))
            return bad(diag, flag, v, "an endpoint (ipc://... or tcp://...)");
        o->drv.frames_ep = v;
        return 0;
    case F_CTL:
        o->drv.ctl_ep = v;
        return 0;
    case F_LOADER:
        o->drv.loader_ep = v;
        return 0;
    case F_RAYCASTERS:
        if (rtp_parse_u32(v, 1, RTP_ASSIGN_MAX, &o->drv.nraycasters))
            return bad(diag, flag, v, "1..256");
        return 0;
    case F_DECOMP:
        w->decomp = rtp_decomp_parse(v);
        return w->decomp ? 0 : bad(diag, flag, v, "screen|object");
    case F_SIZE:
        if (rtp_parse_dims2(v, u) || u[0] > RTP_IMAGE_DIM_MAX || u[1] > RTP_IMAGE_DIM_MAX)
            return bad(diag, flag, v, "WxH, each 1..8192");
        w->width = u[0];
        w->height = u[1];
        return 0;
    case F_ISO:
    case F_OPACITY:
    case F_COLOR:
        return set_surfaces(o, id, flag, v, diag);
    case F_NTH:
        if (rtp_parse_u32(v, 1, RTP_HITS_MAX, &w->nth))
            return bad(diag, flag, v, "1..8");
        return 0;
    case F_SHADE:
        w->shade = parse_shade(v);
        return w->shade ? 0
                        : bad(diag, flag, v,
                              "phong|normals|depth|curv-mean|curv-gauss|curv-2d|"
                              "curvature-raw");
    case F_FILTER:
        w->filter = rtp_filter_parse(v);
        return w->filter ? 0 : bad(diag, flag, v, "cubic|trilinear");
    case F_STEP:
        /* the range FRAME_REQ's validation allows */
        if (rtp_parse_f32(v, 0, 8, RTP_OPEN_LO, &w->step))
            return bad(diag, flag, v, "voxels in (0, 8]");
        return 0;
    case F_FOV:
        if (rtp_parse_f32(v, 0, 180, RTP_OPEN_LO | RTP_OPEN_HI, &w->fov_deg))
            return bad(diag, flag, v, "degrees in (0, 180)");
        return 0;
    case F_REGION:
        if (!parse_uints(v, 6, u) || !u[3] || !u[4] || !u[5])
            return bad(diag, flag, v, "X,Y,Z,W,H,D (origin and size in voxels, sizes > 0)");
        memcpy(w->region_origin, u, sizeof w->region_origin);
        memcpy(w->region_size, u + 3, sizeof w->region_size);
        o->have_region_origin = o->have_region_size = true;
        return 0;
    case F_REGION_SIZE:
        if (rtp_parse_dims3(v, u))
            return bad(diag, flag, v, "XxYxZ (voxels, each > 0)");
        memcpy(w->region_size, u, sizeof w->region_size);
        o->have_region_size = true;
        return 0;
    case F_REGION_ORIGIN:
        if (!parse_uints(v, 3, u))
            return bad(diag, flag, v, "X,Y,Z (voxels >= 0)");
        memcpy(w->region_origin, u, sizeof w->region_origin);
        o->have_region_origin = true;
        return 0;
    case F_EYE:
        if (rtp_parse_vec3(v, w->eye))
            return bad(diag, flag, v, "X,Y,Z (finite, world units)");
        o->have_eye = true;
        return 0;
    case F_CENTER:
        if (rtp_parse_vec3(v, w->center))
            return bad(diag, flag, v, "X,Y,Z (finite, world units)");
        o->have_center = true;
        return 0;
    case F_DEADLINE:
        if (rtp_parse_u32(v, 1, 600000, &w->deadline_ms))
            return bad(diag, flag, v, "milliseconds 1..600000");
        return 0;
    case F_TIMEOUT:
        if (rtp_parse_u32(v, 1, 3600000, &o->timeout_ms))
            return bad(diag, flag, v, "milliseconds 1..3600000");
        return 0;
    case F_IN_FLIGHT:
        if (rtp_parse_u32(v, 1, RTP_VIEW_IN_FLIGHT_MAX, &o->drv.max_in_flight))
            return bad(diag, flag, v, "1..16");
        return 0;
    case F_MAX_MSG:
        if (rtp_parse_u32(v, 1, 4096, &o->drv.max_msg_mb))
            return bad(diag, flag, v, "MiB 1..4096");
        return 0;
    case F_BALANCE: {
        bool on;
        if (rtp_parse_bool(v, &on))
            return bad(diag, flag, v, "on|off");
        o->drv.no_balance = !on;
        return 0;
    }
    case F_VERBOSE:
        o->drv.verbose = 1;
        return 0;
    default:
        assert(!"a shared flag without a case");
        return RTP_EINVAL;
    }
}

int rtp_view_opts_set(struct rtp_view_opts *o, const char *flag, const char *val,
                      struct rtp_diag *diag)
{
    assert(o && flag);
    const struct rtp_view_flag *f = find(shared, NSHARED, flag);
    if (!f)
        return 1;
    assert(!f->value || val);
    return set_one(o, f->id, flag, val, diag);
}

int rtp_view_opts_parse(struct rtp_view_opts *o, int argc, char **argv,
                        const struct rtp_view_flag *own, size_t nown, rtp_view_flag_fn fn,
                        void *ctx, struct rtp_diag *diag)
{
    assert(o && argv && (nown == 0 || (own && fn)));
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        char name[64];
        const char *val = NULL;
        if (a[0] != '-' || !a[1])
            return rtp_diag_set(diag, RTP_EINVAL, "unexpected argument '%s'", a);
        /* "--flag=value" as well as "--flag value" */
        const char *eq = a[1] == '-' ? strchr(a, '=') : NULL;
        size_t len = eq ? (size_t)(eq - a) : strlen(a);
        if (len >= sizeof name)
            return rtp_diag_set(diag, RTP_EINVAL, "unknown flag '%.40s...'", a);
        memcpy(name, a, len);
        name[len] = 0;
        const struct rtp_view_flag *f = find(shared, NSHARED, name);
        bool mine = !f;
        if (mine)
            f = nown ? find(own, nown, name) : NULL;
        if (!f)
            return rtp_diag_set(diag, RTP_EINVAL, "unknown flag '%s'", name);
        if (f->value) {
            if (eq)
                val = eq + 1;
            else if (i + 1 < argc)
                val = argv[++i];
            else
                return rtp_diag_set(diag, RTP_EINVAL, "%s needs a value", name);
        } else if (eq) {
            return rtp_diag_set(diag, RTP_EINVAL, "%s takes no value", name);
        }
        int rc = mine ? fn(ctx, f->id, name, val, diag) : set_one(o, f->id, name, val, diag);
        if (rc)
            return rc;
    }
    return 0;
}

int rtp_view_opts_check(const struct rtp_view_opts *o, struct rtp_diag *diag)
{
    if (!o->drv.pub_ep || !o->drv.frames_ep || !o->drv.ctl_ep || !o->drv.loader_ep)
        return rtp_diag_set(diag, RTP_EINVAL, "--pub, --frame-ep, --ctl and --loader are required");
    uint32_t ns = o->niso ? o->niso : 1;
    if (o->nopacity > ns || o->ncolor > ns)
        return rtp_diag_set(
            diag, RTP_EINVAL, "%s has %u entries but there %s %u surface%s (one per --iso entry)",
            o->nopacity > ns ? "--opacity" : "--color", o->nopacity > ns ? o->nopacity : o->ncolor,
            ns == 1 ? "is" : "are", ns, ns == 1 ? "" : "s");
    return 0;
}

uint32_t rtp_view_opts_timeout_ms(const struct rtp_view_opts *o)
{
    return o->timeout_ms ? o->timeout_ms : RTP_VIEW_TIMEOUT_MS;
}

void rtp_view_opts_view(const struct rtp_view_opts *o, const struct rtp_driver *d,
                        struct rtp_view *v)
{
    const struct rtp_volume_info *vi = rtp_driver_volume(d);
    const struct rtp_view *w = &o->view;
    assert(vi && "rtp_view_opts_view needs VOLUME_INFO");
    rtp_driver_default_view(d, v);
    for (int i = 0; i < 3; i++) {
        uint32_t s = o->have_region_size ? w->region_size[i]
                                         : (vi->expected[i] ? vi->expected[i] : vi->sizes[i]);
        v->region_size[i] = s;
        v->region_origin[i] = o->have_region_origin ? w->region_origin[i]
                              : s < vi->sizes[i]    ? (vi->sizes[i] - s) / 2
                                                    : 0;
    }
    if (w->fov_deg > 0)
        v->fov_deg = w->fov_deg;
    rtp_driver_frame_view(d, v); /* for the region and fov in use */
    if (o->have_center)
        memcpy(v->center, w->center, sizeof v->center);
    if (o->have_eye)
        memcpy(v->eye, w->eye, sizeof v->eye);
    uint32_t ns = o->niso ? o->niso : 1;
    v->nsurf = ns;
    for (uint32_t i = 0; i < ns; i++) {
        struct rtp_surface *s = &v->surf[i];
        if (i < o->niso)
            s->iso = w->surf[i].iso;
        else if (i > 0)
            s->iso = v->surf[0].iso;
        if (i < o->ncolor)
            memcpy(s->rgb, w->surf[i].rgb, sizeof s->rgb);
        else
            memcpy(s->rgb, rtp_surf_palette[i], sizeof s->rgb);
        s->opacity = i < o->nopacity ? w->surf[i].opacity : rtp_surf_default_opacity(i);
    }
    if (w->width && w->height) {
        v->width = w->width;
        v->height = w->height;
    }
    if (w->nth)
        v->nth = w->nth;
    if (w->shade)
        v->shade = w->shade;
    if (w->filter)
        v->filter = w->filter;
    if (w->decomp)
        v->decomp = w->decomp;
    if (w->step > 0)
        v->step = w->step;
    v->deadline_ms = w->deadline_ms;
}

void rtp_view_surfaces_flags(const struct rtp_view *v, char *buf, size_t cap)
{
    uint32_t ns = v->nsurf ? v->nsurf : 1;
    size_t n = 0;
    const char *names[3] = {"--iso", "--opacity", "--color"};
    assert(cap > 0);
    buf[0] = '\0';
    for (int f = 0; f < 3; f++) {
        n += (size_t)snprintf(buf + (n < cap ? n : cap - 1), n < cap ? cap - n : 1, "%s%s ",
                              f ? " " : "", names[f]);
        for (uint32_t i = 0; i < ns; i++) {
            const struct rtp_surface *s = &v->surf[i];
            char e[32];
            if (f == 0)
                snprintf(e, sizeof e, "%.9g", (double)s->iso);
            else if (f == 1)
                snprintf(e, sizeof e, "%.6g", (double)s->opacity);
            else
                snprintf(e, sizeof e, "%02x%02x%02x", (unsigned)lrintf(s->rgb[0] * 255.0f),
                         (unsigned)lrintf(s->rgb[1] * 255.0f),
                         (unsigned)lrintf(s->rgb[2] * 255.0f));
            n += (size_t)snprintf(buf + (n < cap ? n : cap - 1), n < cap ? cap - n : 1, "%s%s",
                                  i ? "," : "", e);
        }
    }
}
