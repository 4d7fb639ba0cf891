/* proto: encoding, decoding and validation of rtpara's messages.
 * One field list per message serves three modes (size, encode, decode), so
 * the encoder and the decoder cannot disagree about the layout. */
#include "proto/proto.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* ---- errors ------------------------------------------------------------ */

static const char *const err_text[] = {
    "success",
#define RTP_ERR(name, text) text,
#include "proto/errors.def"
#undef RTP_ERR
};

const char *rtp_strerror(int code)
{
    size_t n = sizeof err_text / sizeof err_text[0];
    if (code > 0 || (size_t)(-(long)code) >= n)
        return "unknown error";
    return err_text[-code];
}

int rtp_diag_set(struct rtp_diag *diag, int code, const char *fmt, ...)
{
    if (diag) {
        /* through a copy: callers wrap a message, passing diag->msg itself
         * as an argument, and vsnprintf's output must not overlap it */
        char msg[sizeof diag->msg];
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(msg, sizeof msg, fmt, ap);
        va_end(ap);
        memcpy(diag->msg, msg, sizeof msg);
    }
    return code;
}

/* ---- names ------------------------------------------------------------- */

/* The tables come from the lists in proto.h, so a name cannot drift from its
 * value; the asserts pin the values docs/PROTOCOL.md gives. */
#define NAME_(name, text) text,
#define VOXEL_NAME_(name, text, bytes) text,
#define VOXEL_SIZE_(name, text, bytes) bytes,
static const char *const type_names[RTP_MSG_COUNT] = {"unknown", RTP_MSG_TYPE_LIST(NAME_)};
static const char *const role_names[RTP_ROLE_COUNT] = {"unknown", RTP_ROLE_LIST(NAME_)};
static const char *const voxel_names[RTP_VOXEL_COUNT] = {"unknown", RTP_VOXEL_LIST(VOXEL_NAME_)};
static const size_t voxel_sizes[RTP_VOXEL_COUNT] = {0, RTP_VOXEL_LIST(VOXEL_SIZE_)};
static const char *const xfer_names[RTP_XFER_COUNT] = {"unknown", RTP_XFER_LIST(NAME_)};
static const char *const shade_names[RTP_SHADE_COUNT] = {"unknown", RTP_SHADE_LIST(NAME_)};
static const char *const filter_names[RTP_FILTER_COUNT] = {"unknown", RTP_FILTER_LIST(NAME_)};
static const char *const decomp_names[RTP_DECOMP_COUNT] = {"unknown", RTP_DECOMP_LIST(NAME_)};
#undef NAME_
#undef VOXEL_NAME_
#undef VOXEL_SIZE_

_Static_assert(RTP_MSG_HELLO == 1 && RTP_MSG_HEARTBEAT == 3 && RTP_MSG_FRAME_REQ == 8 &&
                   RTP_MSG_ERROR == 11 && RTP_MSG_OCC_REQ == 12 && RTP_MSG_OCC_GRID == 13 &&
                   RTP_MSG_OCC_MAX_REQ == 14 && RTP_MSG_COUNT == 15,
               "message types are wire values (docs/PROTOCOL.md)");
_Static_assert(RTP_ROLE_LOADER == 1 && RTP_ROLE_TOOL == 5 && RTP_ROLE_COUNT == 6,
               "roles are wire values");
_Static_assert(RTP_VOXEL_U8 == 1 && RTP_VOXEL_U16 == 3 && RTP_VOXEL_F32 == 5 &&
                   RTP_VOXEL_COUNT == 6,
               "voxel types are wire values");
_Static_assert(RTP_XFER_SHM == 1 && RTP_XFER_INLINE == 2 && RTP_XFER_COUNT == 3,
               "xfer values are wire values");
_Static_assert(RTP_SHADE_PHONG == 1 && RTP_SHADE_CURV_MEAN == 4 && RTP_SHADE_CURV_RAW == 7 &&
                   RTP_SHADE_COUNT == 8,
               "shading modes are wire values");
_Static_assert(RTP_FILTER_CUBIC == 1 && RTP_FILTER_TRILINEAR == 2 && RTP_FILTER_COUNT == 3,
               "filters are wire values");
_Static_assert(RTP_DECOMP_SCREEN == 1 && RTP_DECOMP_OBJECT == 2 && RTP_DECOMP_COUNT == 3,
               "decompositions are wire values");

#define NAME_OF(table, count, i) ((i) >= 0 && (i) < (count) ? (table)[(i)] : NULL)

const char *rtp_msg_type_name(int t)
{
    return NAME_OF(type_names, RTP_MSG_COUNT, t);
}
const char *rtp_role_name(int r)
{
    return NAME_OF(role_names, RTP_ROLE_COUNT, r);
}
const char *rtp_voxel_name(int v)
{
    return NAME_OF(voxel_names, RTP_VOXEL_COUNT, v);
}
const char *rtp_xfer_name(int x)
{
    return NAME_OF(xfer_names, RTP_XFER_COUNT, x);
}
const char *rtp_shade_name(int s)
{
    return NAME_OF(shade_names, RTP_SHADE_COUNT, s);
}
const char *rtp_filter_name(int f)
{
    return NAME_OF(filter_names, RTP_FILTER_COUNT, f);
}
const char *rtp_decomp_name(int d)
{
    return NAME_OF(decomp_names, RTP_DECOMP_COUNT, d);
}

static int parse_name(const char *const *table, int count, const char *s)
{
    if (!s)
        return 0;
    for (int i = 1; i < count; i++)
        if (strcmp(table[i], s) == 0)
            return i;
    return 0;
}

enum rtp_voxel rtp_voxel_parse(const char *s)
{
    return (enum rtp_voxel)parse_name(voxel_names, RTP_VOXEL_COUNT, s);
}

enum rtp_shade rtp_shade_parse(const char *s)
{
    /* Accept the short spellings users type as well. */
    if (s && strcmp(s, "curv-raw") == 0)
        return RTP_SHADE_CURV_RAW;
    if (s && strcmp(s, "mean") == 0)
        return RTP_SHADE_CURV_MEAN;
    if (s && strcmp(s, "gauss") == 0)
        return RTP_SHADE_CURV_GAUSS;
    return (enum rtp_shade)parse_name(shade_names, RTP_SHADE_COUNT, s);
}

enum rtp_filter rtp_filter_parse(const char *s)
{
    return (enum rtp_filter)parse_name(filter_names, RTP_FILTER_COUNT, s);
}

enum rtp_decomp rtp_decomp_parse(const char *s)
{
    return (enum rtp_decomp)parse_name(decomp_names, RTP_DECOMP_COUNT, s);
}

enum rtp_role rtp_role_parse(const char *s)
{
    return (enum rtp_role)parse_name(role_names, RTP_ROLE_COUNT, s);
}

size_t rtp_voxel_size(enum rtp_voxel v)
{
    return (int)v >= 0 && v < RTP_VOXEL_COUNT ? voxel_sizes[v] : 0;
}

/* ---- surfaces ---------------------------------------------------------- */

const float rtp_surf_palette[RTP_SURF_MAX][3] = {
    {0.9f, 0.8f, 0.7f},    /* bone white: the single surface of versions 1 and 2 */
    {0.82f, 0.50f, 0.43f}, /* skin */
    {0.45f, 0.62f, 0.85f}, /* blue */
    {0.55f, 0.80f, 0.45f}, /* green */
};

float rtp_surf_default_opacity(uint32_t i)
{
    return i == 0 ? 1.0f : 0.3f;
}

void rtp_frame_req_one_surface(struct rtp_frame_req *req, float iso)
{
    memset(req->surf, 0, sizeof req->surf);
    req->nsurf = 1;
    req->surf[0].iso = iso;
    memcpy(req->surf[0].rgb, rtp_surf_palette[0], sizeof req->surf[0].rgb);
    req->surf[0].opacity = 1;
}

void rtp_frame_req_surfaces(const struct rtp_frame_req *req, struct rtp_surf_set *out)
{
    memset(out, 0, sizeof *out);
    uint32_t ns = req->nsurf < RTP_SURF_MAX ? req->nsurf : RTP_SURF_MAX;
    for (uint32_t i = 0; i < ns; i++) {
        if (!(req->surf[i].opacity > 0))
            continue;
        uint32_t k = out->n++;
        /* insertion by isovalue; equal ones keep their order */
        while (k > 0 && req->surf[out->index[k - 1]].iso > req->surf[i].iso) {
            out->index[k] = out->index[k - 1];
            k--;
        }
        out->index[k] = (uint8_t)i;
    }
    out->multi = !(out->n == 1 && req->surf[out->index[0]].opacity == 1.0f);
}

int rtp_surf_blend(const struct rtp_frame_req *req, const uint8_t *bgr, size_t bstride,
                   const uint8_t *surf, size_t sstride, uint32_t n, uint8_t out[3])
{
    float c[3] = {0, 0, 0}, a = 0;
    int first = -1;
    for (uint32_t i = req->nth ? req->nth - 1 : 0; i < n && a < RTP_BLEND_OPAQUE; i++) {
        uint8_t s = surf[i * sstride];
        if (s >= RTP_SURF_MAX || s >= req->nsurf)
            break; /* RTP_SURF_NONE: the list ends */
        float al = req->surf[s].opacity;
        if (!(al > 0))
            continue;
        if (first < 0)
            first = (int)i;
        /* w / 255 once per crossing (a division per channel cost 3x) */
        float w = (1.0f - a) * al, w255 = w * (1.0f / 255.0f);
        for (int j = 0; j < 3; j++)
            c[j] += w255 * (float)bgr[i * bstride + (size_t)j];
        a += w;
    }
    for (int j = 0; j < 3; j++) {
        float v = c[j] * 255.0f + 0.5f;
        out[j] = (uint8_t)(v <= 0 ? 0 : v >= 255 ? 255 : (int)v);
    }
    return first;
}

/* ---- the field cursor -------------------------------------------------- */

enum io_mode { IO_SIZE, IO_ENCODE, IO_DECODE };

struct io {
    enum io_mode mode;
    uint8_t *out;      /* IO_ENCODE */
    const uint8_t *in; /* IO_DECODE */
    size_t cap;        /* bytes available (encode) or given (decode) */
    size_t pos;
    int err;
    const char *msg; /* message type name, for diagnostics */
    struct rtp_diag *diag;
};

/* Records the first failure only: later fields see io->err and do nothing. */
static void io_fail(struct io *io, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static void io_fail(struct io *io, int code, const char *fmt, ...)
{
    if (io->err)
        return;
    io->err = code;
    if (io->diag) {
        char text[200];
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(text, sizeof text, fmt, ap);
        va_end(ap);
        snprintf(io->diag->msg, sizeof io->diag->msg, "%s: %s", io->msg, text);
    }
}

/* Reserves n bytes for a field; returns where they are, or NULL. */
static void *io_take(struct io *io, size_t n, const char *field)
{
    if (io->err)
        return NULL;
    if (io->mode == IO_SIZE) {
        io->pos += n;
        return NULL;
    }
    if (n > io->cap - io->pos) {
        if (io->mode == IO_DECODE)
            io_fail(io, RTP_ETRUNC, "field '%s' needs %zu bytes at offset %zu but only %zu remain",
                    field, n, io->pos + RTP_HEADER_SIZE, io->cap - io->pos);
        else
            io_fail(io, RTP_ETRUNC, "buffer too small at field '%s'", field);
        return NULL;
    }
    /* Decode hands out pointers into the caller's const input; the fields
     * only ever read through them. */
    void *p = io->mode == IO_DECODE ? (void *)(io->in + io->pos) : (void *)(io->out + io->pos);
    io->pos += n;
    return p;
}

/* Fixed-width little-endian fields. In IO_ENCODE and IO_SIZE the value is
 * only read, so const structs may be passed through a cast. */
static void io_le(struct io *io, void *v, size_t n, const char *field)
{
    uint8_t *p = io_take(io, n, field);
    if (!p)
        return;
    uint8_t *b = v;
    /* The wire is little-endian; rtpara's hosts are too (checked below). */
    if (io->mode == IO_DECODE)
        memcpy(b, p, n);
    else
        memcpy(p, b, n);
}

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "rtpara's codec assumes a little-endian host"
#endif

static void io_u8(struct io *io, uint8_t *v, const char *f)
{
    io_le(io, v, 1, f);
}
static void io_u32(struct io *io, uint32_t *v, const char *f)
{
    io_le(io, v, 4, f);
}
static void io_i32(struct io *io, int32_t *v, const char *f)
{
    io_le(io, v, 4, f);
}
static void io_u64(struct io *io, uint64_t *v, const char *f)
{
    io_le(io, v, 8, f);
}
static void io_f32(struct io *io, float *v, const char *f)
{
    io_le(io, v, 4, f);
}
static void io_f64(struct io *io, double *v, const char *f)
{
    io_le(io, v, 8, f);
}

static void io_u32n(struct io *io, uint32_t *v, int n, const char *f)
{
    for (int i = 0; i < n; i++)
        io_u32(io, &v[i], f);
}

static void io_f32n(struct io *io, float *v, int n, const char *f)
{
    for (int i = 0; i < n; i++)
        io_f32(io, &v[i], f);
}

/* A string: u16 length, then bytes without NUL. cap includes the NUL. */
static void io_str(struct io *io, char *s, size_t cap, const char *field)
{
    uint16_t n = 0;
    if (io->mode != IO_DECODE) {
        size_t len = strnlen(s, cap);
        if (len >= cap) {
            io_fail(io, RTP_EINVAL, "string '%s' is not terminated", field);
            return;
        }
        n = (uint16_t)len;
    }
    io_le(io, &n, 2, field);
    if (io->err)
        return;
    if (io->mode == IO_DECODE && (size_t)n >= cap) {
        io_fail(io, RTP_ERANGE, "string '%s' has length %u, at most %zu allowed", field,
                (unsigned)n, cap - 1);
        return;
    }
    uint8_t *p = io_take(io, n, field);
    if (!p)
        return;
    if (io->mode == IO_DECODE) {
        if (memchr(p, 0, n)) {
            io_fail(io, RTP_EFORMAT, "string '%s' contains a NUL byte", field);
            return;
        }
        memcpy(s, p, n);
        s[n] = '\0';
    } else if (io->mode == IO_ENCODE) {
        memcpy(p, s, n);
    }
}

/* Bulk bytes: decode points *ptr into the input; encode copies from *ptr. */
static void io_bulk(struct io *io, const uint8_t **ptr, size_t n, const char *field)
{
    if (io->mode == IO_ENCODE && n && !*ptr) {
        io_fail(io, RTP_EINVAL, "bulk field '%s' has no data", field);
        return;
    }
    uint8_t *p = io_take(io, n, field);
    if (!p)
        return;
    if (io->mode == IO_DECODE)
        *ptr = p;
    else if (n)
        memcpy(p, *ptr, n);
}

/* A count that a later array uses: checked against max before use. */
static void io_count(struct io *io, uint32_t *n, uint32_t max, const char *field)
{
    io_u32(io, n, field);
    if (!io->err && *n > max)
        io_fail(io, RTP_ERANGE, "count '%s' is %u, at most %u allowed", field, (unsigned)*n,
                (unsigned)max);
}

/* ---- the field lists ---------------------------------------------------- */

static void io_hello(struct io *io, struct rtp_hello *m)
{
    io_u8(io, &m->role, "role");
    io_u32(io, &m->rank, "rank");
    io_u32(io, &m->pid, "pid");
    io_str(io, m->host, sizeof m->host, "host");
    io_str(io, m->text, sizeof m->text, "text");
}

static void io_heartbeat(struct io *io, struct rtp_heartbeat *m)
{
    io_u8(io, &m->role, "role");
    io_u32(io, &m->rank, "rank");
    io_u64(io, &m->seq, "seq");
    io_u64(io, &m->time_us, "time_us");
}

static void io_volume_info(struct io *io, struct rtp_volume_info *m)
{
    io_u32(io, &m->req_id, "req_id");
    io_str(io, m->source, sizeof m->source, "source");
    io_str(io, m->format, sizeof m->format, "format");
    io_u32n(io, m->sizes, 3, "sizes");
    io_u32n(io, m->expected, 3, "expected");
    io_u8(io, &m->orig_type, "orig_type");
    io_u8(io, &m->orig_bits, "orig_bits");
    io_u8(io, &m->served_type, "served_type");
    io_u8(io, &m->served_bits, "served_bits");
    io_f32n(io, m->spacing, 3, "spacing");
    io_f64(io, &m->range[0], "range");
    io_f64(io, &m->range[1], "range");
    io_f64(io, &m->scale, "scale");
    io_f64(io, &m->offset, "offset");
    io_count(io, &m->nbins, RTP_HIST_BINS_MAX, "nbins");
    io_f64(io, &m->hist_lo, "hist_lo");
    io_f64(io, &m->hist_hi, "hist_hi");
    io_bulk(io, &m->hist, (size_t)m->nbins * 4, "hist");
}

static void io_brick_req(struct io *io, struct rtp_brick_req *m)
{
    io_u32(io, &m->req_id, "req_id");
    io_u32n(io, m->origin, 3, "origin");
    io_u32n(io, m->size, 3, "size");
    io_u32(io, &m->ghost, "ghost");
    io_u8(io, &m->xfer, "xfer");
}

static void io_brick(struct io *io, struct rtp_brick *m)
{
    io_u32(io, &m->req_id, "req_id");
    io_u8(io, &m->xfer, "xfer");
    io_u8(io, &m->type, "type");
    io_u32n(io, m->origin, 3, "origin");
    io_u32n(io, m->size, 3, "size");
    io_u32n(io, m->inner_origin, 3, "inner_origin");
    io_u32n(io, m->inner_size, 3, "inner_size");
    io_u64(io, &m->generation, "generation");
    if (io->err)
        return;
    if (m->xfer == RTP_XFER_SHM) {
        io_str(io, m->shm_name, sizeof m->shm_name, "shm_name");
        io_u64(io, &m->shm_size, "shm_size");
        io_u64(io, &m->offset, "offset");
        io_u64(io, &m->stride_y, "stride_y");
        io_u64(io, &m->stride_z, "stride_z");
    } else if (m->xfer == RTP_XFER_INLINE) {
        io_u64(io, &m->nbytes, "nbytes");
        if (io->err)
            return;
        if (io->mode == IO_DECODE && m->nbytes > io->cap - io->pos) {
            io_fail(io, RTP_ETRUNC, "nbytes is %llu but only %zu bytes remain",
                    (unsigned long long)m->nbytes, io->cap - io->pos);
            return;
        }
        io_bulk(io, &m->voxels, (size_t)m->nbytes, "voxels");
    } else {
        io_fail(io, RTP_ERANGE, "xfer is %u, not shm (1) or inline (2)", (unsigned)m->xfer);
    }
}

static void io_frame_req(struct io *io, struct rtp_frame_req *m)
{
    io_u64(io, &m->frame_id, "frame_id");
    io_f32n(io, m->eye, 3, "eye");
    io_f32n(io, m->center, 3, "center");
    io_f32n(io, m->up, 3, "up");
    io_f32(io, &m->fov_deg, "fov_deg");
    io_u32(io, &m->width, "width");
    io_u32(io, &m->height, "height");
    io_count(io, &m->nsurf, RTP_SURF_MAX, "nsurf");
    if (!io->err && m->nsurf == 0)
        io_fail(io, RTP_ERANGE, "nsurf is 0, not in 1..%d", RTP_SURF_MAX);
    for (uint32_t i = 0; i < m->nsurf && !io->err; i++) {
        io_f32(io, &m->surf[i].iso, "surf.iso");
        io_f32n(io, m->surf[i].rgb, 3, "surf.rgb");
        io_f32(io, &m->surf[i].opacity, "surf.opacity");
    }
    io_u32(io, &m->nth, "nth");
    io_u8(io, &m->shade, "shade");
    io_u8(io, &m->filter, "filter");
    io_u8(io, &m->decomp, "decomp");
    io_u8(io, &m->flags, "flags");
    io_f32(io, &m->step, "step");
    io_u32n(io, m->region_origin, 3, "region_origin");
    io_u32n(io, m->region_size, 3, "region_size");
    io_u32(io, &m->deadline_ms, "deadline_ms");
    io_count(io, &m->nassign, RTP_ASSIGN_MAX, "nassign");
    for (uint32_t i = 0; i < m->nassign && !io->err; i++) {
        io_u32(io, &m->assign[i].rank, "assign.rank");
        io_u32n(io, m->assign[i].box, 6, "assign.box");
    }
}

/* cpu_ms's offset in a FRAMELET: the header, frame_id, rank, decomp,
 * nlayers, has_curv, width, height, x, y, w, h and render_ms before it
 * (io_framelet; tests/proto/test_proto.c checks the two agree). */
#define FRAMELET_CPU_OFFSET (RTP_HEADER_SIZE + 8 + 4 + 3 * 1 + 6 * 4 + 4)

int rtp_framelet_patch_cpu(uint8_t *buf, size_t len, float cpu_ms, struct rtp_diag *diag)
{
    enum rtp_msg_type t = RTP_MSG_UNKNOWN;
    int rc = rtp_msg_peek(buf, len, &t, NULL, diag);
    if (rc)
        return rtp_diag_set(diag, RTP_EINVAL, "patch cpu_ms: %s", diag ? diag->msg : "");
    if (t != RTP_MSG_FRAMELET || len < FRAMELET_CPU_OFFSET + 4)
        return rtp_diag_set(diag, RTP_EINVAL, "patch cpu_ms: a %s of %zu bytes, not a FRAMELET",
                            rtp_msg_type_name(t), len);
    if (!isfinite(cpu_ms) || cpu_ms < 0)
        return rtp_diag_set(diag, RTP_EINVAL, "FRAMELET: cpu_ms is %g", (double)cpu_ms);
    memcpy(buf + FRAMELET_CPU_OFFSET, &cpu_ms, 4);
    return 0;
}

size_t rtp_framelet_pixels_size(const struct rtp_framelet *f)
{
    size_t px = (size_t)f->w * f->h * f->nlayers;
    return px * 3 + px * 4 + (f->has_curv ? px * 8 : 0) + (f->has_surf ? px : 0);
}

size_t rtp_frame_pixels_size(const struct rtp_frame *f)
{
    size_t px = (size_t)f->width * f->height;
    return px * 3 + px * 4 + (f->has_curv ? px * 8 : 0);
}

/* Checks an image rectangle before its pixel arrays are sized from it. */
static bool io_dims_ok(struct io *io, uint32_t w, uint32_t h, const char *what)
{
    if (io->err)
        return false;
    if (w == 0 || h == 0 || w > RTP_IMAGE_DIM_MAX || h > RTP_IMAGE_DIM_MAX) {
        io_fail(io, RTP_ERANGE, "%s %ux%u outside 1..%d", what, (unsigned)w, (unsigned)h,
                RTP_IMAGE_DIM_MAX);
        return false;
    }
    return true;
}

static void io_framelet(struct io *io, struct rtp_framelet *m)
{
    io_u64(io, &m->frame_id, "frame_id");
    io_u32(io, &m->rank, "rank");
    io_u8(io, &m->decomp, "decomp");
    io_u8(io, &m->nlayers, "nlayers");
    io_u8(io, &m->has_curv, "has_curv");
    io_u32(io, &m->width, "width");
    io_u32(io, &m->height, "height");
    io_u32(io, &m->x, "x");
    io_u32(io, &m->y, "y");
    io_u32(io, &m->w, "w");
    io_u32(io, &m->h, "h");
    io_f32(io, &m->render_ms, "render_ms");
    io_f32(io, &m->cpu_ms, "cpu_ms");
    io_u32(io, &m->pixels, "pixels");
    io_u8(io, &m->has_surf, "has_surf");
    /* an object-space framelet of 0x0 pixels: a brick no ray of the image
     * reaches, or empty at this isovalue */
    bool empty = m->decomp == RTP_DECOMP_OBJECT && m->w == 0 && m->h == 0;
    if (!empty && !io_dims_ok(io, m->w, m->h, "tile size w x h"))
        return;
    if (m->nlayers < 1 || m->nlayers > RTP_HITS_MAX) {
        io_fail(io, RTP_ERANGE, "nlayers is %u, not in 1..%d", (unsigned)m->nlayers, RTP_HITS_MAX);
        return;
    }
    size_t px = (size_t)m->w * m->h * m->nlayers;
    io_bulk(io, &m->bgr, px * 3, "bgr");
    io_bulk(io, &m->depth, px * 4, "depth");
    if (m->has_curv)
        io_bulk(io, &m->curv, px * 8, "curv");
    if (m->has_surf)
        io_bulk(io, &m->surf, px, "surf");
}

static void io_frame(struct io *io, struct rtp_frame *m)
{
    io_u64(io, &m->frame_id, "frame_id");
    io_u32(io, &m->width, "width");
    io_u32(io, &m->height, "height");
    io_u8(io, &m->flags, "flags");
    io_u8(io, &m->has_curv, "has_curv");
    io_f32(io, &m->composite_ms, "composite_ms");
    io_f32(io, &m->total_ms, "total_ms");
    io_count(io, &m->nranks, RTP_ASSIGN_MAX, "nranks");
    for (uint32_t i = 0; i < m->nranks && !io->err; i++) {
        io_u32(io, &m->ranks[i].rank, "ranks.rank");
        io_f32(io, &m->ranks[i].render_ms, "ranks.render_ms");
        io_f32(io, &m->ranks[i].cpu_ms, "ranks.cpu_ms");
        io_u32(io, &m->ranks[i].pixels, "ranks.pixels");
    }
    io_count(io, &m->nmissing, RTP_ASSIGN_MAX, "nmissing");
    for (uint32_t i = 0; i < m->nmissing && !io->err; i++)
        io_u32(io, &m->missing[i], "missing");
    if (!io_dims_ok(io, m->width, m->height, "image size"))
        return;
    size_t px = (size_t)m->width * m->height;
    io_bulk(io, &m->bgr, px * 3, "bgr");
    io_bulk(io, &m->depth, px * 4, "depth");
    if (m->has_curv)
        io_bulk(io, &m->curv, px * 8, "curv");
}

static void io_error(struct io *io, struct rtp_error_msg *m)
{
    io_i32(io, &m->code, "code");
    io_u8(io, &m->role, "role");
    io_u32(io, &m->rank, "rank");
    io_str(io, m->text, sizeof m->text, "text");
}

static void io_occ_grid(struct io *io, struct rtp_occ_grid *m)
{
    io_u32(io, &m->req_id, "req_id");
    io_u64(io, &m->generation, "generation");
    io_u32n(io, m->sizes, 3, "sizes");
    io_u32(io, &m->block, "block");
    io_u32n(io, m->dims, 3, "dims");
    io_f32(io, &m->absmax, "absmax");
    if (io->err)
        return;
    /* the counts are checked before they size the bulk part */
    if (m->block == 0 || m->block > RTP_OCC_BLOCK_MAX) {
        io_fail(io, RTP_ERANGE, "block is %u, not in 1..%d", (unsigned)m->block, RTP_OCC_BLOCK_MAX);
        return;
    }
    uint64_t n = 1;
    for (int i = 0; i < 3; i++) {
        if (m->sizes[i] == 0 || m->sizes[i] > RTP_VOLUME_DIM_MAX) {
            io_fail(io, RTP_ERANGE, "sizes %ux%ux%u outside 1..%d", (unsigned)m->sizes[0],
                    (unsigned)m->sizes[1], (unsigned)m->sizes[2], RTP_VOLUME_DIM_MAX);
            return;
        }
        uint32_t want = (m->sizes[i] + m->block - 1) / m->block;
        if (m->dims[i] != want) {
            io_fail(io, RTP_ERANGE, "dims axis %d is %u, but sizes %u in blocks of %u need %u", i,
                    (unsigned)m->dims[i], (unsigned)m->sizes[i], (unsigned)m->block,
                    (unsigned)want);
            return;
        }
        n *= m->dims[i];
    }
    if (n > RTP_OCC_CELLS_MAX) {
        io_fail(io, RTP_ERANGE, "dims %ux%ux%u are %llu blocks, at most %u", (unsigned)m->dims[0],
                (unsigned)m->dims[1], (unsigned)m->dims[2], (unsigned long long)n,
                (unsigned)RTP_OCC_CELLS_MAX);
        return;
    }
    io_bulk(io, &m->values, (size_t)n * 4, "values");
}

static void io_body(struct io *io, struct rtp_msg *m)
{
    switch (m->type) {
    case RTP_MSG_HELLO:
    case RTP_MSG_BYE:
        io_hello(io, &m->u.hello);
        break;
    case RTP_MSG_HEARTBEAT:
        io_heartbeat(io, &m->u.heartbeat);
        break;
    case RTP_MSG_VOLUME_INFO_REQ:
        io_u32(io, &m->u.volume_info_req.req_id, "req_id");
        break;
    case RTP_MSG_VOLUME_INFO:
        io_volume_info(io, &m->u.volume_info);
        break;
    case RTP_MSG_BRICK_REQ:
        io_brick_req(io, &m->u.brick_req);
        break;
    case RTP_MSG_BRICK:
        io_brick(io, &m->u.brick);
        break;
    case RTP_MSG_FRAME_REQ:
        io_frame_req(io, &m->u.frame_req);
        break;
    case RTP_MSG_FRAMELET:
        io_framelet(io, &m->u.framelet);
        break;
    case RTP_MSG_FRAME:
        io_frame(io, &m->u.frame);
        break;
    case RTP_MSG_ERROR:
        io_error(io, &m->u.error);
        break;
    case RTP_MSG_OCC_REQ:
    case RTP_MSG_OCC_MAX_REQ:
        io_u32(io, &m->u.occ_req.req_id, "req_id");
        break;
    case RTP_MSG_OCC_GRID:
        io_occ_grid(io, &m->u.occ_grid);
        break;
    default:
        io_fail(io, RTP_ETYPE, "type %d is unknown", (int)m->type);
    }
}

/* ---- validation --------------------------------------------------------- */

#define VFAIL(...) return rtp_diag_set(diag, RTP_ERANGE, __VA_ARGS__)

static bool finite3(const float v[3])
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

static int check_vol_dims(const uint32_t d[3], const char *msg, const char *field,
                          struct rtp_diag *diag)
{
    for (int i = 0; i < 3; i++)
        if (d[i] == 0 || d[i] > RTP_VOLUME_DIM_MAX)
            VFAIL("%s: %s %ux%ux%u outside 1..%d", msg, field, (unsigned)d[0], (unsigned)d[1],
                  (unsigned)d[2], RTP_VOLUME_DIM_MAX);
    return 0;
}

static int check_role(uint8_t role, const char *msg, struct rtp_diag *diag)
{
    if (role == RTP_ROLE_UNKNOWN || role >= RTP_ROLE_COUNT)
        VFAIL("%s: role is %u, not in 1..%d", msg, (unsigned)role, RTP_ROLE_COUNT - 1);
    return 0;
}

static int validate_volume_info(const struct rtp_volume_info *m, struct rtp_diag *diag)
{
    const char *M = "VOLUME_INFO";
    int rc = check_vol_dims(m->sizes, M, "sizes", diag);
    if (rc)
        return rc;
    for (int i = 0; i < 3; i++)
        if (m->expected[i] == 0 || m->expected[i] > m->sizes[i])
            VFAIL("%s: expected %ux%ux%u not within sizes %ux%ux%u", M, (unsigned)m->expected[0],
                  (unsigned)m->expected[1], (unsigned)m->expected[2], (unsigned)m->sizes[0],
                  (unsigned)m->sizes[1], (unsigned)m->sizes[2]);
    if (m->orig_type == 0 || m->orig_type >= RTP_VOXEL_COUNT)
        VFAIL("%s: orig_type is %u", M, (unsigned)m->orig_type);
    if (m->served_type != RTP_VOXEL_U8 && m->served_type != RTP_VOXEL_U16 &&
        m->served_type != RTP_VOXEL_F32)
        VFAIL("%s: served_type is %u, not u8, u16 or f32", M, (unsigned)m->served_type);
    if (m->served_bits == 0 || m->served_bits > 32 || m->orig_bits == 0 || m->orig_bits > 32)
        VFAIL("%s: bits are %u (original) and %u (served), not in 1..32", M, (unsigned)m->orig_bits,
              (unsigned)m->served_bits);
    for (int i = 0; i < 3; i++)
        if (!isfinite(m->spacing[i]) || m->spacing[i] <= 0)
            VFAIL("%s: spacing %g,%g,%g is not finite and positive", M, (double)m->spacing[0],
                  (double)m->spacing[1], (double)m->spacing[2]);
    if (!isfinite(m->range[0]) || !isfinite(m->range[1]) || m->range[0] > m->range[1])
        VFAIL("%s: range %g..%g is not a finite interval", M, m->range[0], m->range[1]);
    if (!isfinite(m->scale) || m->scale == 0 || !isfinite(m->offset))
        VFAIL("%s: scale %g, offset %g: scale must be finite and non-zero", M, m->scale, m->offset);
    if (!isfinite(m->hist_lo) || !isfinite(m->hist_hi) || m->hist_lo > m->hist_hi)
        VFAIL("%s: histogram range %g..%g is not a finite interval", M, m->hist_lo, m->hist_hi);
    return 0;
}

static int validate_box(const uint32_t o[3], const uint32_t s[3], const char *M, const char *field,
                        struct rtp_diag *diag)
{
    int rc = check_vol_dims(s, M, field, diag);
    if (rc)
        return rc;
    for (int i = 0; i < 3; i++)
        if (o[i] > RTP_VOLUME_DIM_MAX - s[i])
            VFAIL("%s: %s origin %u,%u,%u + size %ux%ux%u exceeds %d", M, field, (unsigned)o[0],
                  (unsigned)o[1], (unsigned)o[2], (unsigned)s[0], (unsigned)s[1], (unsigned)s[2],
                  RTP_VOLUME_DIM_MAX);
    return 0;
}

static int validate_brick(const struct rtp_brick *m, struct rtp_diag *diag)
{
    const char *M = "BRICK";
    int rc = validate_box(m->origin, m->size, M, "box", diag);
    if (!rc)
        rc = validate_box(m->inner_origin, m->inner_size, M, "inner box", diag);
    if (rc)
        return rc;
    for (int i = 0; i < 3; i++)
        if (m->inner_origin[i] < m->origin[i] ||
            m->inner_origin[i] + m->inner_size[i] > m->origin[i] + m->size[i])
            VFAIL("%s: inner box axis %d [%u, %u) is not inside the box [%u, %u)", M, i,
                  (unsigned)m->inner_origin[i], (unsigned)(m->inner_origin[i] + m->inner_size[i]),
                  (unsigned)m->origin[i], (unsigned)(m->origin[i] + m->size[i]));
    size_t vs = rtp_voxel_size((enum rtp_voxel)m->type);
    if (!vs)
        VFAIL("%s: type is %u, not a voxel type", M, (unsigned)m->type);
    uint64_t nvox = (uint64_t)m->size[0] * m->size[1] * m->size[2];
    if (m->xfer == RTP_XFER_INLINE) {
        if (m->nbytes != nvox * vs)
            VFAIL("%s: nbytes is %llu but box %ux%ux%u of %s needs %llu", M,
                  (unsigned long long)m->nbytes, (unsigned)m->size[0], (unsigned)m->size[1],
                  (unsigned)m->size[2], rtp_voxel_name(m->type), (unsigned long long)(nvox * vs));
    } else if (m->xfer == RTP_XFER_SHM) {
        if (m->shm_name[0] != '/')
            VFAIL("%s: shm_name '%s' does not start with '/'", M, m->shm_name);
        if (strchr(m->shm_name + 1, '/'))
            VFAIL("%s: shm_name '%s' has a '/' after the first", M, m->shm_name);
        /* The last voxel must lie inside the segment; overflow-safe. */
        uint64_t row = (uint64_t)m->size[0] * vs;
        if (m->stride_y < row || m->stride_z < m->stride_y * (m->size[1] - 1) + row)
            VFAIL("%s: strides y %llu, z %llu too small for box %ux%ux%u", M,
                  (unsigned long long)m->stride_y, (unsigned long long)m->stride_z,
                  (unsigned)m->size[0], (unsigned)m->size[1], (unsigned)m->size[2]);
        if (m->stride_z > m->shm_size || m->offset > m->shm_size ||
            (m->size[2] - 1) > (m->shm_size - m->offset) / (m->stride_z ? m->stride_z : 1) ||
            m->offset + (uint64_t)(m->size[2] - 1) * m->stride_z +
                    (uint64_t)(m->size[1] - 1) * m->stride_y + row >
                m->shm_size)
            VFAIL("%s: box at offset %llu with stride_z %llu overruns the "
                  "segment of %llu bytes",
                  M, (unsigned long long)m->offset, (unsigned long long)m->stride_z,
                  (unsigned long long)m->shm_size);
    } else {
        VFAIL("%s: xfer is %u", M, (unsigned)m->xfer);
    }
    return 0;
}

static int validate_frame_req(const struct rtp_frame_req *m, struct rtp_diag *diag)
{
    const char *M = "FRAME_REQ";
    if (!finite3(m->eye) || !finite3(m->center) || !finite3(m->up))
        VFAIL("%s: camera eye/center/up has a non-finite value", M);
    float f[3] = {m->center[0] - m->eye[0], m->center[1] - m->eye[1], m->center[2] - m->eye[2]};
    float fl = sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    if (!(fl > 0) || !isfinite(fl))
        VFAIL("%s: eye equals center (%g,%g,%g)", M, (double)m->eye[0], (double)m->eye[1],
              (double)m->eye[2]);
    float c[3] = {f[1] * m->up[2] - f[2] * m->up[1], f[2] * m->up[0] - f[0] * m->up[2],
                  f[0] * m->up[1] - f[1] * m->up[0]};
    float cl = sqrtf(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    if (!(cl > 1e-6f * fl) || !isfinite(cl))
        VFAIL("%s: up (%g,%g,%g) is zero or parallel to the view direction", M, (double)m->up[0],
              (double)m->up[1], (double)m->up[2]);
    if (!isfinite(m->fov_deg) || m->fov_deg <= 0 || m->fov_deg >= 180)
        VFAIL("%s: fov_deg is %g, not in (0, 180)", M, (double)m->fov_deg);
    if (m->width == 0 || m->height == 0 || m->width > RTP_IMAGE_DIM_MAX ||
        m->height > RTP_IMAGE_DIM_MAX)
        VFAIL("%s: image %ux%u outside 1..%d", M, (unsigned)m->width, (unsigned)m->height,
              RTP_IMAGE_DIM_MAX);
    if (m->nsurf < 1 || m->nsurf > RTP_SURF_MAX)
        VFAIL("%s: nsurf is %u, not in 1..%d", M, (unsigned)m->nsurf, RTP_SURF_MAX);
    for (uint32_t i = 0; i < m->nsurf; i++) {
        const struct rtp_surface *sf = &m->surf[i];
        if (!isfinite(sf->iso))
            VFAIL("%s: surf[%u].iso %g is not finite", M, (unsigned)i, (double)sf->iso);
        for (int j = 0; j < 3; j++)
            if (!(sf->rgb[j] >= 0 && sf->rgb[j] <= 1)) /* NaN fails too */
                VFAIL("%s: surf[%u].rgb[%d] %g not in [0, 1]", M, (unsigned)i, j,
                      (double)sf->rgb[j]);
        if (!(sf->opacity >= 0 && sf->opacity <= 1))
            VFAIL("%s: surf[%u].opacity %g not in [0, 1]", M, (unsigned)i, (double)sf->opacity);
    }
    if (m->nth < 1 || m->nth > RTP_HITS_MAX)
        VFAIL("%s: nth is %u, not in 1..%d", M, (unsigned)m->nth, RTP_HITS_MAX);
    if (m->shade == 0 || m->shade >= RTP_SHADE_COUNT)
        VFAIL("%s: shade is %u", M, (unsigned)m->shade);
    if (m->filter == 0 || m->filter >= RTP_FILTER_COUNT)
        VFAIL("%s: filter is %u", M, (unsigned)m->filter);
    if (m->decomp == 0 || m->decomp >= RTP_DECOMP_COUNT)
        VFAIL("%s: decomp is %u", M, (unsigned)m->decomp);
    if (!isfinite(m->step) || m->step <= 0 || m->step > 8)
        VFAIL("%s: step is %g voxels, not in (0, 8]", M, (double)m->step);
    int rc = validate_box(m->region_origin, m->region_size, M, "region", diag);
    if (rc)
        return rc;
    for (uint32_t i = 0; i < m->nassign; i++) {
        const struct rtp_assign *a = &m->assign[i];
        for (uint32_t j = 0; j < i; j++)
            if (m->assign[j].rank == a->rank)
                VFAIL("%s: assign[%u] repeats rank %u", M, (unsigned)i, (unsigned)a->rank);
        if (m->decomp == RTP_DECOMP_SCREEN) {
            const uint32_t *b = a->box;
            if (b[2] == 0 || b[3] == 0 || b[0] >= m->width || b[1] >= m->height ||
                b[2] > m->width - b[0] || b[3] > m->height - b[1])
                VFAIL("%s: assign[%u] tile %u,%u %ux%u is not inside the %ux%u "
                      "image",
                      M, (unsigned)i, (unsigned)b[0], (unsigned)b[1], (unsigned)b[2],
                      (unsigned)b[3], (unsigned)m->width, (unsigned)m->height);
        } else {
            const uint32_t *o = a->box, *s = a->box + 3;
            for (int k = 0; k < 3; k++)
                if (s[k] == 0 || o[k] < m->region_origin[k] ||
                    o[k] - m->region_origin[k] > m->region_size[k] ||
                    s[k] > m->region_size[k] - (o[k] - m->region_origin[k]))
                    VFAIL("%s: assign[%u] brick axis %d [%u, %u) is not inside "
                          "the region [%u, %u)",
                          M, (unsigned)i, k, (unsigned)o[k], (unsigned)(o[k] + s[k]),
                          (unsigned)m->region_origin[k],
                          (unsigned)(m->region_origin[k] + m->region_size[k]));
        }
    }
    return 0;
}

static int validate_framelet(const struct rtp_framelet *m, struct rtp_diag *diag)
{
    const char *M = "FRAMELET";
    if (m->decomp == 0 || m->decomp >= RTP_DECOMP_COUNT)
        VFAIL("%s: decomp is %u", M, (unsigned)m->decomp);
    if (m->width == 0 || m->height == 0 || m->width > RTP_IMAGE_DIM_MAX ||
        m->height > RTP_IMAGE_DIM_MAX)
        VFAIL("%s: image %ux%u outside 1..%d", M, (unsigned)m->width, (unsigned)m->height,
              RTP_IMAGE_DIM_MAX);
    bool empty = m->decomp == RTP_DECOMP_OBJECT && m->w == 0 && m->h == 0 && m->x == 0 &&
                 m->y == 0; /* a brick with nothing to show */
    if (!empty && (m->w == 0 || m->h == 0 || m->x >= m->width || m->y >= m->height ||
                   m->w > m->width - m->x || m->h > m->height - m->y))
        VFAIL("%s: tile %u,%u %ux%u is not inside the %ux%u image", M, (unsigned)m->x,
              (unsigned)m->y, (unsigned)m->w, (unsigned)m->h, (unsigned)m->width,
              (unsigned)m->height);
    if (m->nlayers < 1 || m->nlayers > RTP_HITS_MAX)
        VFAIL("%s: nlayers is %u", M, (unsigned)m->nlayers);
    if (m->has_curv > 1)
        VFAIL("%s: has_curv is %u, not 0 or 1", M, (unsigned)m->has_curv);
    if (m->has_surf > 1)
        VFAIL("%s: has_surf is %u, not 0 or 1", M, (unsigned)m->has_surf);
    if (!isfinite(m->render_ms) || m->render_ms < 0)
        VFAIL("%s: render_ms is %g", M, (double)m->render_ms);
    if (!isfinite(m->cpu_ms) || m->cpu_ms < 0)
        VFAIL("%s: cpu_ms is %g", M, (double)m->cpu_ms);
    if (m->pixels > (uint64_t)m->w * m->h)
        VFAIL("%s: pixels is %u, more than the %ux%u rectangle holds", M, (unsigned)m->pixels,
              (unsigned)m->w, (unsigned)m->h);
    return 0;
}

static int validate_frame(const struct rtp_frame *m, struct rtp_diag *diag)
{
    const char *M = "FRAME";
    if (m->has_curv > 1)
        VFAIL("%s: has_curv is %u, not 0 or 1", M, (unsigned)m->has_curv);
    if (m->flags & ~RTP_FRAME_DEGRADED)
        VFAIL("%s: flags 0x%x has unknown bits", M, (unsigned)m->flags);
    if (!isfinite(m->composite_ms) || m->composite_ms < 0 || !isfinite(m->total_ms) ||
        m->total_ms < 0)
        VFAIL("%s: composite_ms %g / total_ms %g", M, (double)m->composite_ms, (double)m->total_ms);
    for (uint32_t i = 0; i < m->nranks; i++)
        if (!isfinite(m->ranks[i].render_ms) || m->ranks[i].render_ms < 0)
            VFAIL("%s: ranks[%u].render_ms is %g", M, (unsigned)i, (double)m->ranks[i].render_ms);
    for (uint32_t i = 0; i < m->nranks; i++)
        if (!isfinite(m->ranks[i].cpu_ms) || m->ranks[i].cpu_ms < 0)
            VFAIL("%s: ranks[%u].cpu_ms is %g", M, (unsigned)i, (double)m->ranks[i].cpu_ms);
        else if (m->ranks[i].pixels > (uint64_t)m->width * m->height)
            VFAIL("%s: ranks[%u].pixels is %u, more than the %ux%u image holds", M, (unsigned)i,
                  (unsigned)m->ranks[i].pixels, (unsigned)m->width, (unsigned)m->height);
    if (m->nmissing && !(m->flags & RTP_FRAME_DEGRADED))
        VFAIL("%s: %u ranks missing but the frame is not marked degraded", M,
              (unsigned)m->nmissing);
    return 0;
}

static int validate_occ_grid(const struct rtp_occ_grid *m, struct rtp_diag *diag)
{
    const char *M = "OCC_GRID";
    int rc = check_vol_dims(m->sizes, M, "sizes", diag);
    if (rc)
        return rc;
    if (m->block == 0 || m->block > RTP_OCC_BLOCK_MAX)
        VFAIL("%s: block is %u, not in 1..%d", M, (unsigned)m->block, RTP_OCC_BLOCK_MAX);
    uint64_t n = 1;
    for (int i = 0; i < 3; i++) {
        if (m->dims[i] != (m->sizes[i] + m->block - 1) / m->block)
            VFAIL("%s: dims axis %d is %u, but sizes %u in blocks of %u need %u", M, i,
                  (unsigned)m->dims[i], (unsigned)m->sizes[i], (unsigned)m->block,
                  (unsigned)((m->sizes[i] + m->block - 1) / m->block));
        n *= m->dims[i];
    }
    if (n > RTP_OCC_CELLS_MAX)
        VFAIL("%s: %llu blocks, at most %u", M, (unsigned long long)n, (unsigned)RTP_OCC_CELLS_MAX);
    if (!(m->absmax >= 0.0f) || !isfinite(m->absmax))
        VFAIL("%s: absmax is %g, not finite and >= 0", M, (double)m->absmax);
    return 0;
}

int rtp_msg_validate(const struct rtp_msg *m, struct rtp_diag *diag)
{
    switch (m->type) {
    case RTP_MSG_HELLO:
    case RTP_MSG_BYE:
        return check_role(m->u.hello.role, rtp_msg_type_name(m->type), diag);
    case RTP_MSG_HEARTBEAT:
        return check_role(m->u.heartbeat.role, "HEARTBEAT", diag);
    case RTP_MSG_VOLUME_INFO_REQ:
        return 0;
    case RTP_MSG_VOLUME_INFO:
        return validate_volume_info(&m->u.volume_info, diag);
    case RTP_MSG_BRICK_REQ: {
        const struct rtp_brick_req *b = &m->u.brick_req;
        int rc = validate_box(b->origin, b->size, "BRICK_REQ", "box", diag);
        if (rc)
            return rc;
        if (b->ghost > 64)
            VFAIL("BRICK_REQ: ghost is %u, at most 64", (unsigned)b->ghost);
        if (b->xfer == 0 || b->xfer >= RTP_XFER_COUNT)
            VFAIL("BRICK_REQ: xfer is %u, not shm (1) or inline (2)", (unsigned)b->xfer);
        return 0;
    }
    case RTP_MSG_BRICK:
        return validate_brick(&m->u.brick, diag);
    case RTP_MSG_FRAME_REQ:
        return validate_frame_req(&m->u.frame_req, diag);
    case RTP_MSG_FRAMELET:
        return validate_framelet(&m->u.framelet, diag);
    case RTP_MSG_FRAME:
        return validate_frame(&m->u.frame, diag);
    case RTP_MSG_ERROR:
        if (m->u.error.code > 0)
            VFAIL("ERROR: code is %d, not 0 or negative", (int)m->u.error.code);
        if (m->u.error.role >= RTP_ROLE_COUNT)
            VFAIL("ERROR: role is %u", (unsigned)m->u.error.role);
        return 0;
    case RTP_MSG_OCC_REQ:
    case RTP_MSG_OCC_MAX_REQ:
        return 0;
    case RTP_MSG_OCC_GRID:
        return validate_occ_grid(&m->u.occ_grid, diag);
    default:
        return rtp_diag_set(diag, RTP_ETYPE, "message type %d is unknown", (int)m->type);
    }
}

/* ---- the entry points --------------------------------------------------- */

int rtp_msg_peek(const uint8_t *buf, size_t len, enum rtp_msg_type *type, uint32_t *payload_len,
                 struct rtp_diag *diag)
{
    if (len < RTP_HEADER_SIZE)
        return rtp_diag_set(diag, RTP_ETRUNC,
                            "message of %zu bytes is shorter than the %d-byte header", len,
                            RTP_HEADER_SIZE);
    uint32_t magic, plen, reserved;
    uint16_t version, t;
    memcpy(&magic, buf, 4);
    memcpy(&version, buf + 4, 2);
    memcpy(&t, buf + 6, 2);
    memcpy(&plen, buf + 8, 4);
    memcpy(&reserved, buf + 12, 4);
    if (magic != RTP_MAGIC)
        return rtp_diag_set(diag, RTP_EMAGIC, "magic is 0x%08x, not 0x%08x (\"RTP1\")",
                            (unsigned)magic, (unsigned)RTP_MAGIC);
    if (version != RTP_VERSION)
        return rtp_diag_set(diag, RTP_EVERSION, "version is %u, this build speaks %d",
                            (unsigned)version, RTP_VERSION);
    if (t == RTP_MSG_UNKNOWN || t >= RTP_MSG_COUNT)
        return rtp_diag_set(diag, RTP_ETYPE, "type is %u, not in 1..%d", (unsigned)t,
                            RTP_MSG_COUNT - 1);
    if (reserved != 0)
        return rtp_diag_set(diag, RTP_EFORMAT, "%s: reserved header field is 0x%x, not 0",
                            rtp_msg_type_name(t), (unsigned)reserved);
    if ((size_t)plen != len - RTP_HEADER_SIZE)
        return rtp_diag_set(diag, RTP_ELENGTH,
                            "%s: length field says %u payload bytes but %zu were given",
                            rtp_msg_type_name(t), (unsigned)plen, len - RTP_HEADER_SIZE);
    if (type)
        *type = (enum rtp_msg_type)t;
    if (payload_len)
        *payload_len = plen;
    return 0;
}

int rtp_msg_decode(const uint8_t *buf, size_t len, struct rtp_msg *out, struct rtp_diag *diag)
{
    enum rtp_msg_type type = RTP_MSG_UNKNOWN;
    int rc = rtp_msg_peek(buf, len, &type, NULL, diag);
    if (rc)
        return rc;
    memset(out, 0, sizeof *out);
    out->type = type;
    struct io io = {
        .mode = IO_DECODE,
        .in = buf + RTP_HEADER_SIZE,
        .cap = len - RTP_HEADER_SIZE,
        .msg = rtp_msg_type_name(type),
        .diag = diag,
    };
    io_body(&io, out);
    if (io.err)
        return io.err;
    if (io.pos != io.cap)
        return rtp_diag_set(diag, RTP_ELENGTH, "%s: %zu bytes left over after the last field",
                            io.msg, io.cap - io.pos);
    return rtp_msg_validate(out, diag);
}

size_t rtp_msg_encoded_size(const struct rtp_msg *m)
{
    struct io io = {.mode = IO_SIZE, .msg = rtp_msg_type_name(m->type)};
    io_body(&io, (struct rtp_msg *)m); /* read only in these modes */
    return io.err ? 0 : RTP_HEADER_SIZE + io.pos;
}

int rtp_msg_encode(const struct rtp_msg *m, uint8_t *buf, size_t cap, size_t *len,
                   struct rtp_diag *diag)
{
    int rc = rtp_msg_validate(m, diag);
    if (rc)
        return rc;
    size_t need = rtp_msg_encoded_size(m);
    if (need == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "%s: cannot be encoded", rtp_msg_type_name(m->type));
    if (need > RTP_MSG_SIZE_MAX)
        return rtp_diag_set(diag, RTP_ERANGE, "%s: %zu bytes exceed the limit of %zu",
                            rtp_msg_type_name(m->type), need, RTP_MSG_SIZE_MAX);
    if (cap < need)
        return rtp_diag_set(diag, RTP_ETRUNC, "%s: needs %zu bytes, buffer has %zu",
                            rtp_msg_type_name(m->type), need, cap);
    uint32_t magic = RTP_MAGIC, plen = (uint32_t)(need - RTP_HEADER_SIZE), zero = 0;
    uint16_t version = RTP_VERSION, t = (uint16_t)m->type;
    memcpy(buf, &magic, sizeof magic);
    memcpy(buf + 4, &version, sizeof version);
    memcpy(buf + 6, &t, sizeof t);
    memcpy(buf + 8, &plen, sizeof plen);
    memcpy(buf + 12, &zero, sizeof zero);
    struct io io = {
        .mode = IO_ENCODE,
        .out = buf + RTP_HEADER_SIZE,
        .cap = need - RTP_HEADER_SIZE,
        .msg = rtp_msg_type_name(m->type),
        .diag = diag,
    };
    io_body(&io, (struct rtp_msg *)m); /* read only in these modes */
    if (io.err)
        return io.err;
    if (len)
        *len = need;
    return 0;
}
