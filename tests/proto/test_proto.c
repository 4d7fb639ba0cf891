/* Tests of proto/: message round trips, a corpus of malformed messages,
 * random mutations, the recorded-message file and the small parsers. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "proto/net.h"
#include "proto/proto.h"
#include "proto/record.h"
#include "tests/tap.h"

static uint8_t pixels[64 * 64 * 15 * 2];
static uint8_t hist[256 * 4];

static void fill_frame_req(struct rtp_msg *m)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_FRAME_REQ;
    struct rtp_frame_req *r = &m->u.frame_req;
    r->frame_id = 42;
    float eye[3] = {1, 2, 300}, c[3] = {32, 32, 32}, up[3] = {0, 1, 0};
    memcpy(r->eye, eye, sizeof eye);
    memcpy(r->center, c, sizeof c);
    memcpy(r->up, up, sizeof up);
    r->fov_deg = 30;
    r->width = 64;
    r->height = 48;
    r->nsurf = 2;
    r->surf[0] = (struct rtp_surface){.iso = 0.5f, .rgb = {0.9f, 0.8f, 0.7f}, .opacity = 1};
    r->surf[1] = (struct rtp_surface){.iso = 0.25f, .rgb = {0.82f, 0.5f, 0.43f}, .opacity = 0.3f};
    r->nth = 2;
    r->shade = RTP_SHADE_PHONG;
    r->filter = RTP_FILTER_CUBIC;
    r->decomp = RTP_DECOMP_SCREEN;
    r->step = 0.5f;
    for (int i = 0; i < 3; i++)
        r->region_size[i] = 64;
    r->deadline_ms = 500;
    r->nassign = 2;
    r->assign[0] = (struct rtp_assign){.rank = 0, .box = {0, 0, 64, 24, 0, 0}};
    r->assign[1] = (struct rtp_assign){.rank = 1, .box = {0, 24, 64, 24, 0, 0}};
}

static void fill_framelet(struct rtp_msg *m)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_FRAMELET;
    struct rtp_framelet *f = &m->u.framelet;
    f->frame_id = 7;
    f->rank = 3;
    f->decomp = RTP_DECOMP_OBJECT;
    f->nlayers = 2;
    f->has_curv = 1;
    f->width = 32;
    f->height = 16;
    f->w = 32;
    f->h = 16;
    f->render_ms = 12.5f;
    f->cpu_ms = 11.75f;
    f->pixels = 400;
    f->bgr = pixels;
    f->depth = pixels + 4096;
    f->curv = pixels + 16384;
    f->has_surf = 1;
    f->surf = pixels + 32768;
}

static void fill_frame(struct rtp_msg *m)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_FRAME;
    struct rtp_frame *f = &m->u.frame;
    f->frame_id = 9;
    f->width = 20;
    f->height = 10;
    f->flags = RTP_FRAME_DEGRADED;
    f->composite_ms = 1.5f;
    f->total_ms = 30;
    f->nranks = 2;
    f->ranks[0] = (struct rtp_rank_time){0, 10, 9.5f, 120};
    f->ranks[1] = (struct rtp_rank_time){1, 11, 10.25f, 200};
    f->nmissing = 1;
    f->missing[0] = 2;
    f->bgr = pixels;
    f->depth = pixels + 1000;
}

static void fill_volume_info(struct rtp_msg *m)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_VOLUME_INFO;
    struct rtp_volume_info *v = &m->u.volume_info;
    v->req_id = 1;
    strcpy(v->source, "head.nrrd");
    strcpy(v->format, "nrrd");
    uint32_t s[3] = {256, 256, 128};
    memcpy(v->sizes, s, sizeof s);
    memcpy(v->expected, s, sizeof s);
    v->orig_type = RTP_VOXEL_U16;
    v->orig_bits = 16;
    v->served_type = RTP_VOXEL_U8;
    v->served_bits = 8;
    v->spacing[0] = v->spacing[1] = 0.9f;
    v->spacing[2] = 1.5f;
    v->range[0] = 0;
    v->range[1] = 4095;
    v->scale = 4095.0 / 255;
    v->offset = 0;
    v->nbins = 256;
    v->hist_lo = 0;
    v->hist_hi = 255;
    v->hist = hist;
}

static void fill_brick(struct rtp_msg *m, enum rtp_xfer x)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_BRICK;
    struct rtp_brick *b = &m->u.brick;
    b->req_id = 5;
    b->xfer = (uint8_t)x;
    b->type = RTP_VOXEL_U8;
    uint32_t o[3] = {0, 0, 0}, s[3] = {10, 12, 14}, io[3] = {0, 0, 2}, is[3] = {8, 10, 10};
    memcpy(b->origin, o, sizeof o);
    memcpy(b->size, s, sizeof s);
    memcpy(b->inner_origin, io, sizeof io);
    memcpy(b->inner_size, is, sizeof is);
    b->generation = 3;
    if (x == RTP_XFER_SHM) {
        strcpy(b->shm_name, "/rtpara-0-test");
        b->shm_size = 4096 + 64 * 64 * 64;
        b->offset = 4096;
        b->stride_y = 64;
        b->stride_z = 64 * 64;
    } else {
        b->nbytes = 10 * 12 * 14;
        b->voxels = pixels;
    }
}

static void fill_others(struct rtp_msg *m, int which)
{
    memset(m, 0, sizeof *m);
    switch (which) {
    case 0:
        m->type = RTP_MSG_HELLO;
        m->u.hello.role = RTP_ROLE_RAYCASTER;
        m->u.hello.rank = 3;
        m->u.hello.pid = 1234;
        strcpy(m->u.hello.host, "node1");
        strcpy(m->u.hello.text, "rtp-raycaster");
        break;
    case 1:
        m->type = RTP_MSG_BYE;
        m->u.hello.role = RTP_ROLE_LOADER;
        strcpy(m->u.hello.text, "signal");
        break;
    case 2:
        m->type = RTP_MSG_HEARTBEAT;
        m->u.heartbeat.role = RTP_ROLE_COMPOSITOR;
        m->u.heartbeat.seq = 99;
        m->u.heartbeat.time_us = 123456789;
        break;
    case 3:
        m->type = RTP_MSG_VOLUME_INFO_REQ;
        m->u.volume_info_req.req_id = 77;
        break;
    case 4:
        m->type = RTP_MSG_BRICK_REQ;
        m->u.brick_req = (struct rtp_brick_req){
            .req_id = 1, .origin = {1, 2, 3}, .size = {4, 5, 6}, .ghost = 3, .xfer = RTP_XFER_SHM};
        break;
    default:
        m->type = RTP_MSG_ERROR;
        m->u.error.code = RTP_ERANGE;
        m->u.error.role = RTP_ROLE_LOADER;
        strcpy(m->u.error.text, "BRICK_REQ: box outside the volume");
        break;
    }
}

/* an OCC_GRID of a 20x12x9 volume in blocks of 8: 3x2x2 mins */
static void fill_occ_grid(struct rtp_msg *m)
{
    memset(m, 0, sizeof *m);
    m->type = RTP_MSG_OCC_GRID;
    struct rtp_occ_grid *o = &m->u.occ_grid;
    o->req_id = 8;
    o->generation = 77;
    o->sizes[0] = 20;
    o->sizes[1] = 12;
    o->sizes[2] = 9;
    o->block = 8;
    o->dims[0] = 3;
    o->dims[1] = 2;
    o->dims[2] = 2;
    o->absmax = 1000.0f;
    o->values = pixels;
}

#define NSAMPLES 15
static void fill_sample(struct rtp_msg *m, int i)
{
    if (i == 12 || i == 14) {
        memset(m, 0, sizeof *m);
        m->type = i == 12 ? RTP_MSG_OCC_REQ : RTP_MSG_OCC_MAX_REQ;
        m->u.occ_req.req_id = 41 + (uint32_t)i;
    } else if (i == 13)
        fill_occ_grid(m);
    else if (i < 6)
        fill_others(m, i);
    else if (i == 6)
        fill_frame_req(m);
    else if (i == 7)
        fill_framelet(m);
    else if (i == 8)
        fill_frame(m);
    else if (i == 9)
        fill_volume_info(m);
    else if (i == 10)
        fill_brick(m, RTP_XFER_SHM);
    else
        fill_brick(m, RTP_XFER_INLINE);
}

static uint8_t enc[1 << 17], enc2[1 << 17];

static void test_round_trips(void)
{
    for (int i = 0; i < NSAMPLES; i++) {
        struct rtp_msg m, d;
        struct rtp_diag diag = {""};
        fill_sample(&m, i);
        const char *name = rtp_msg_type_name(m.type);
        size_t len = 0, len2 = 0;
        int rc = rtp_msg_encode(&m, enc, sizeof enc, &len, &diag);
        if (!tap_ok(rc == 0 && len == rtp_msg_encoded_size(&m), "encode %s (%s)", name, diag.msg))
            continue;
        rc = rtp_msg_decode(enc, len, &d, &diag);
        tap_ok(rc == 0 && d.type == m.type, "decode %s (%s)", name, diag.msg);
        rc = rtp_msg_encode(&d, enc2, sizeof enc2, &len2, &diag);
        tap_ok(rc == 0 && len2 == len && memcmp(enc, enc2, len) == 0,
               "%s re-encodes to the same bytes", name);
        /* Every proper prefix must be refused without a crash. */
        int bad = 0;
        for (size_t cut = 0; cut < len; cut++) {
            struct rtp_msg t;
            if (rtp_msg_decode(enc, cut, &t, NULL) == 0)
                bad++;
        }
        tap_ok(bad == 0, "%s: all %zu truncations refused", name, len);
    }
    struct rtp_msg m, d;
    fill_frame_req(&m);
    size_t len;
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    rtp_msg_decode(enc, len, &d, NULL);
    tap_ok(d.u.frame_req.nassign == 2 && d.u.frame_req.assign[1].box[1] == 24 &&
               d.u.frame_req.eye[2] == 300 && d.u.frame_req.nth == 2 && d.u.frame_req.nsurf == 2 &&
               d.u.frame_req.surf[1].iso == 0.25f && d.u.frame_req.surf[1].opacity == 0.3f &&
               d.u.frame_req.surf[1].rgb[2] == 0.43f && d.u.frame_req.surf[0].rgb[0] == 0.9f &&
               len == 16 + 8 + 40 + 8 + 4 + 40 + 4 + 4 + 4 + 24 + 4 + 4 + 2 * 28,
           "FRAME_REQ fields survive the round trip");
    fill_framelet(&m);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    rtp_msg_decode(enc, len, &d, NULL);
    tap_ok(memcmp(d.u.framelet.depth, pixels + 4096, 32 * 16 * 2 * 4) == 0 &&
               memcmp(d.u.framelet.curv, pixels + 16384, 32 * 16 * 2 * 8) == 0,
           "FRAMELET pixel layers survive the round trip");
    tap_ok(d.u.framelet.render_ms == 12.5f && d.u.framelet.cpu_ms == 11.75f &&
               d.u.framelet.pixels == 400,
           "FRAMELET render_ms, cpu_ms and pixels survive the round trip");
    tap_ok(d.u.framelet.has_surf == 1 &&
               memcmp(d.u.framelet.surf, pixels + 32768, 32 * 16 * 2) == 0 &&
               len == 16 + 8 + 4 + 3 + 24 + 4 + 4 + 4 + 1 + 32 * 16 * 2 * (3 + 4 + 8 + 1),
           "FRAMELET surf plane (u8 per hit) survives the round trip, after curv");
    struct rtp_diag diag = {""};
    int rc = rtp_framelet_patch_cpu(enc, len, 99.5f, &diag);
    rtp_msg_decode(enc, len, &d, NULL);
    tap_ok(rc == 0 && d.u.framelet.cpu_ms == 99.5f && d.u.framelet.render_ms == 12.5f &&
               d.u.framelet.pixels == 400,
           "rtp_framelet_patch_cpu writes cpu_ms where the decoder reads it (%s)", diag.msg);
    rc = rtp_framelet_patch_cpu(enc, len, -2.0f, &diag);
    tap_ok(rc == RTP_EINVAL && strstr(diag.msg, "cpu_ms is -2"), "patch refuses cpu_ms -2 (%s)",
           diag.msg);
    fill_frame(&m);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    rc = rtp_framelet_patch_cpu(enc, len, 1.0f, &diag);
    tap_ok(rc == RTP_EINVAL && strstr(diag.msg, "not a FRAMELET"), "patch refuses a FRAME (%s)",
           diag.msg);
    rtp_msg_decode(enc, len, &d, NULL);
    tap_ok(d.u.frame.nranks == 2 && d.u.frame.ranks[1].rank == 1 &&
               d.u.frame.ranks[1].render_ms == 11 && d.u.frame.ranks[1].cpu_ms == 10.25f &&
               d.u.frame.ranks[1].pixels == 200 && d.u.frame.ranks[0].pixels == 120,
           "FRAME per-rank render_ms, cpu_ms and pixels survive the round trip");
    /* object space: 0x0, no pixels (a brick with nothing to show) */
    fill_framelet(&m);
    m.u.framelet.w = m.u.framelet.h = 0;
    m.u.framelet.pixels = 0;
    int re = rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    int rd = re ? re : rtp_msg_decode(enc, len, &d, NULL);
    tap_ok(re == 0 && rd == 0 && d.u.framelet.w == 0 && d.u.framelet.h == 0 &&
               d.u.framelet.nlayers == 2,
           "an object-space 0x0 FRAMELET round-trips (%d, %d)", re, rd);
    m.u.framelet.decomp = RTP_DECOMP_SCREEN;
    tap_ok(rtp_msg_encode(&m, enc, sizeof enc, &len, NULL) != 0,
           "a screen-space 0x0 FRAMELET is refused");
    m.u.framelet.decomp = RTP_DECOMP_OBJECT;
    m.u.framelet.x = 3;
    tap_ok(rtp_msg_encode(&m, enc, sizeof enc, &len, NULL) != 0,
           "an object-space 0x0 FRAMELET at x = 3 is refused");
}

/* Encodes a valid message, lets edit() damage the struct or the bytes, and
 * checks the decoder refuses it with the expected code and a message that
 * names the field. */
struct bad_case {
    const char *what;
    int sample;
    void (*edit_msg)(struct rtp_msg *);
    size_t byte_off; /* if edit_msg is NULL: overwrite 4 bytes here */
    uint32_t byte_val;
    int want;
    const char *needle;
};

static void e_nan_eye(struct rtp_msg *m)
{
    m->u.frame_req.eye[0] = NAN;
}
static void e_inf_fov(struct rtp_msg *m)
{
    m->u.frame_req.fov_deg = INFINITY;
}
static void e_width0(struct rtp_msg *m)
{
    m->u.frame_req.width = 0;
}
static void e_width_big(struct rtp_msg *m)
{
    m->u.frame_req.width = 9000;
}
static void e_shade(struct rtp_msg *m)
{
    m->u.frame_req.shade = 77;
}
static void e_nth(struct rtp_msg *m)
{
    m->u.frame_req.nth = 9;
}
static void e_tile(struct rtp_msg *m)
{
    m->u.frame_req.assign[1].box[3] = 25;
}
static void e_duprank(struct rtp_msg *m)
{
    m->u.frame_req.assign[1].rank = 0;
}
static void e_step(struct rtp_msg *m)
{
    m->u.frame_req.step = -1;
}
static void e_upparallel(struct rtp_msg *m)
{
    struct rtp_frame_req *r = &m->u.frame_req;
    for (int i = 0; i < 3; i++)
        r->up[i] = r->center[i] - r->eye[i];
}
static void e_region(struct rtp_msg *m)
{
    m->u.frame_req.region_size[2] = 0;
}
static void e_surf_opacity(struct rtp_msg *m)
{
    m->u.frame_req.surf[1].opacity = 1.5f;
}
static void e_surf_rgb(struct rtp_msg *m)
{
    m->u.frame_req.surf[0].rgb[2] = -0.25f;
}
static void e_surf_rgb_nan(struct rtp_msg *m)
{
    m->u.frame_req.surf[1].rgb[0] = NAN;
}
static void e_surf_iso(struct rtp_msg *m)
{
    m->u.frame_req.surf[1].iso = INFINITY;
}
static void e_surf_opacity_nan(struct rtp_msg *m)
{
    m->u.frame_req.surf[0].opacity = NAN;
}
static void e_nsurf0(struct rtp_msg *m)
{
    m->u.frame_req.nsurf = 0;
}
static void e_hassurf(struct rtp_msg *m)
{
    m->u.framelet.has_surf = 2;
}
static void e_nlayers(struct rtp_msg *m)
{
    m->u.framelet.nlayers = 0;
}
static void e_fltile(struct rtp_msg *m)
{
    m->u.framelet.x = 1;
}
static void e_flcpu(struct rtp_msg *m)
{
    m->u.framelet.cpu_ms = -1;
}
static void e_flpixels(struct rtp_msg *m)
{
    m->u.framelet.pixels = 32 * 16 + 1;
}
static void e_frcpu(struct rtp_msg *m)
{
    m->u.frame.ranks[1].cpu_ms = NAN;
}
static void e_frpixels(struct rtp_msg *m)
{
    m->u.frame.ranks[0].pixels = 201;
}
static void e_missing(struct rtp_msg *m)
{
    m->u.frame.flags = 0;
}
static void e_spacing(struct rtp_msg *m)
{
    m->u.volume_info.spacing[1] = 0;
}
static void e_expected(struct rtp_msg *m)
{
    m->u.volume_info.expected[0] = 300;
}
static void e_served(struct rtp_msg *m)
{
    m->u.volume_info.served_type = RTP_VOXEL_I16;
}
static void e_inner(struct rtp_msg *m)
{
    m->u.brick.inner_origin[2] = 5;
}
static void e_shmrun(struct rtp_msg *m)
{
    m->u.brick.shm_size = 5000;
}
static void e_shmname(struct rtp_msg *m)
{
    strcpy(m->u.brick.shm_name, "rtpara");
}
static void e_nbytes(struct rtp_msg *m)
{
    m->u.brick.nbytes = 10;
}
static void e_role(struct rtp_msg *m)
{
    m->u.hello.role = 9;
}

static void e_occ_huge(struct rtp_msg *m)
{
    struct rtp_occ_grid *o = &m->u.occ_grid;
    o->sizes[0] = o->sizes[1] = o->sizes[2] = 16384;
    o->block = 1;
    o->dims[0] = o->dims[1] = o->dims[2] = 16384;
}
static void e_occ_nan(struct rtp_msg *m)
{
    m->u.occ_grid.absmax = NAN;
}

static const struct bad_case bad_cases[] = {
    {"wrong magic", 0, NULL, 0, 0x12345678, RTP_EMAGIC, "magic"},
    {"version 1 (before the per-rank costs)", 0, NULL, 4, 0x00020001, RTP_EVERSION,
     "version is 1, this build speaks 3"},
    {"version 2 (one isovalue, no surfaces)", 0, NULL, 4, 0x00020002, RTP_EVERSION,
     "version is 2, this build speaks 3"},
    {"unknown type", 0, NULL, 4, 0x00630000 | RTP_VERSION, RTP_ETYPE, "type"},
    {"length field too large", 0, NULL, 8, 1000, RTP_ELENGTH, "length"},
    {"reserved header bits", 0, NULL, 12, 1, RTP_EFORMAT, "reserved"},
    {"nassign too large", 6, NULL, 16 + 8 + 40 + 8 + 4 + 2 * 20 + 4 + 4 + 4 + 24 + 4, 1000,
     RTP_ERANGE, "nassign"},
    {"nsurf 0 on the wire", 6, NULL, 16 + 8 + 40 + 8, 0, RTP_ERANGE, "FRAME_REQ: nsurf is 0"},
    {"nsurf 5 on the wire", 6, NULL, 16 + 8 + 40 + 8, 5, RTP_ERANGE, "'nsurf' is 5, at most 4"},
    {"nsurf 0", 6, e_nsurf0, 0, 0, RTP_ERANGE, "FRAME_REQ: nsurf is 0, not in 1..4"},
    {"surface opacity 1.5", 6, e_surf_opacity, 0, 0, RTP_ERANGE,
     "FRAME_REQ: surf[1].opacity 1.5 not in [0, 1]"},
    {"surface opacity NaN", 6, e_surf_opacity_nan, 0, 0, RTP_ERANGE,
     "FRAME_REQ: surf[0].opacity nan not in [0, 1]"},
    {"surface colour below 0", 6, e_surf_rgb, 0, 0, RTP_ERANGE,
     "FRAME_REQ: surf[0].rgb[2] -0.25 not in [0, 1]"},
    {"surface colour NaN", 6, e_surf_rgb_nan, 0, 0, RTP_ERANGE, "surf[1].rgb[0] nan"},
    {"surface iso infinite", 6, e_surf_iso, 0, 0, RTP_ERANGE, "surf[1].iso inf is not finite"},
    {"NaN eye", 6, e_nan_eye, 0, 0, RTP_ERANGE, "non-finite"},
    {"infinite fov", 6, e_inf_fov, 0, 0, RTP_ERANGE, "fov_deg"},
    {"zero width", 6, e_width0, 0, 0, RTP_ERANGE, "image 0x48"},
    {"huge width", 6, e_width_big, 0, 0, RTP_ERANGE, "9000"},
    {"shade out of range", 6, e_shade, 0, 0, RTP_ERANGE, "shade is 77"},
    {"nth out of range", 6, e_nth, 0, 0, RTP_ERANGE, "nth is 9"},
    {"tile outside image", 6, e_tile, 0, 0, RTP_ERANGE, "assign[1] tile"},
    {"duplicate rank", 6, e_duprank, 0, 0, RTP_ERANGE, "repeats rank 0"},
    {"negative step", 6, e_step, 0, 0, RTP_ERANGE, "step"},
    {"up parallel to view", 6, e_upparallel, 0, 0, RTP_ERANGE, "parallel"},
    {"empty region", 6, e_region, 0, 0, RTP_ERANGE, "region"},
    {"framelet nlayers 0", 7, e_nlayers, 0, 0, RTP_ERANGE, "nlayers"},
    {"framelet has_surf 2", 7, e_hassurf, 0, 0, RTP_ERANGE, "FRAMELET: has_surf is 2, not 0 or 1"},
    {"framelet tile outside", 7, e_fltile, 0, 0, RTP_ERANGE, "tile 1,0 32x16"},
    {"framelet negative cpu_ms", 7, e_flcpu, 0, 0, RTP_ERANGE, "FRAMELET: cpu_ms is -1"},
    {"framelet pixels beyond its rectangle", 7, e_flpixels, 0, 0, RTP_ERANGE,
     "pixels is 513, more than the 32x16"},
    {"frame NaN cpu_ms", 8, e_frcpu, 0, 0, RTP_ERANGE, "ranks[1].cpu_ms is nan"},
    {"frame pixels beyond the image", 8, e_frpixels, 0, 0, RTP_ERANGE,
     "ranks[0].pixels is 201, more than the 20x10"},
    {"missing without degraded", 8, e_missing, 0, 0, RTP_ERANGE, "degraded"},
    {"zero spacing", 9, e_spacing, 0, 0, RTP_ERANGE, "spacing"},
    {"expected beyond sizes", 9, e_expected, 0, 0, RTP_ERANGE, "expected 300"},
    {"served type i16", 9, e_served, 0, 0, RTP_ERANGE, "served_type is 4"},
    {"inner box outside", 10, e_inner, 0, 0, RTP_ERANGE, "inner box axis 2"},
    {"shm overrun", 10, e_shmrun, 0, 0, RTP_ERANGE, "overruns"},
    {"shm name", 10, e_shmname, 0, 0, RTP_ERANGE, "shm_name"},
    {"inline nbytes", 11, e_nbytes, 0, 0, RTP_ERANGE, "nbytes is 10"},
    {"hello role", 0, e_role, 0, 0, RTP_ERANGE, "role is 9"},
    /* OCC_GRID: the header is 16 bytes, then req_id 4, generation 8,
     * sizes 12, block 4 (at 40), dims 12 (at 44), absmax 4 (at 56) */
    {"occ block 0", 13, NULL, 40, 0, RTP_ERANGE, "block is 0"},
    {"occ block too large", 13, NULL, 40, 4096, RTP_ERANGE, "block is 4096"},
    {"occ dims not sizes / block", 13, NULL, 44, 4, RTP_ERANGE, "dims axis 0 is 4"},
    {"occ sizes 0", 13, NULL, 28, 0, RTP_ERANGE, "sizes 0x12x9"},
    {"occ huge grid", 13, e_occ_huge, 0, 0, RTP_ERANGE, "at most 4194304"},
    {"occ absmax NaN", 13, e_occ_nan, 0, 0, RTP_ERANGE, "absmax is nan"},
};

/* Header damage is done on the bytes; field damage on the struct. The
 * encoder refuses an invalid struct (returns (size_t)-1 here); the decoder
 * runs the same rtp_msg_validate on every message it decodes, so the test
 * checks that function's verdict and message for those cases. */
static size_t encode_case(struct rtp_msg *m, const struct bad_case *c)
{
    size_t len = 0;
    if (!c->edit_msg) {
        rtp_msg_encode(m, enc, sizeof enc, &len, NULL);
        memcpy(enc + c->byte_off, &c->byte_val, 4);
        return len;
    }
    c->edit_msg(m);
    if (rtp_msg_encode(m, enc, sizeof enc, &len, NULL) == 0)
        return 0; /* the encoder accepted it: the case fails below */
    return (size_t)-1;
}

static void test_malformed(void)
{
    for (size_t i = 0; i < sizeof bad_cases / sizeof bad_cases[0]; i++) {
        const struct bad_case *c = &bad_cases[i];
        struct rtp_msg m, d;
        struct rtp_diag diag = {""};
        fill_sample(&m, c->sample);
        size_t len = encode_case(&m, c);
        int rc = 0;
        if (len == (size_t)-1)
            rc = rtp_msg_validate(&m, &diag);
        else if (len != 0)
            rc = rtp_msg_decode(enc, len, &d, &diag);
        tap_ok(rc == c->want && strstr(diag.msg, c->needle) != NULL,
               "refuses %s: code %d (want %d), \"%s\"", c->what, rc, c->want, diag.msg);
    }
    /* Bytes left over after the last field. */
    struct rtp_msg m, d;
    struct rtp_diag diag = {""};
    fill_others(&m, 2);
    size_t len;
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    enc[len] = 0;
    uint32_t plen = (uint32_t)(len - RTP_HEADER_SIZE + 1);
    memcpy(enc + 8, &plen, 4);
    int rc = rtp_msg_decode(enc, len + 1, &d, &diag);
    tap_ok(rc == RTP_ELENGTH && strstr(diag.msg, "left over"), "refuses trailing bytes (%s)",
           diag.msg);
    /* A string holding a NUL byte. */
    fill_others(&m, 0);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    size_t host_at = RTP_HEADER_SIZE + 1 + 4 + 4 + 2;
    enc[host_at + 2] = 0;
    rc = rtp_msg_decode(enc, len, &d, &diag);
    tap_ok(rc == RTP_EFORMAT && strstr(diag.msg, "host"), "refuses a NUL inside a string (%s)",
           diag.msg);
    /* A string length beyond the field. */
    uint16_t big = 300;
    fill_others(&m, 0);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    memcpy(enc + host_at - 2, &big, 2);
    rc = rtp_msg_decode(enc, len, &d, &diag);
    tap_ok(rc == RTP_ERANGE && strstr(diag.msg, "length 300"), "refuses a long string (%s)",
           diag.msg);
    /* Inline brick whose nbytes claims more than was sent. */
    fill_brick(&m, RTP_XFER_INLINE);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    uint64_t huge = (uint64_t)1 << 40;
    memcpy(enc + len - 10 * 12 * 14 - 8, &huge, 8);
    rc = rtp_msg_decode(enc, len, &d, &diag);
    tap_ok(rc == RTP_ETRUNC && strstr(diag.msg, "nbytes"), "refuses a forged nbytes (%s)",
           diag.msg);
    /* A framelet whose pixel arrays are cut short. */
    fill_framelet(&m);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    plen = (uint32_t)(len - 1100 - RTP_HEADER_SIZE); /* into curv, before surf */
    memcpy(enc + 8, &plen, 4);
    rc = rtp_msg_decode(enc, len - 1100, &d, &diag);
    tap_ok(rc == RTP_ETRUNC && strstr(diag.msg, "curv"), "refuses short pixel arrays (%s)",
           diag.msg);
    /* Cut inside the new fields: the diagnostic names field and offset. */
    fill_framelet(&m);
    rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
    plen = 59 + 2 - RTP_HEADER_SIZE;
    memcpy(enc + 8, &plen, 4);
    rc = rtp_msg_decode(enc, 59 + 2, &d, &diag);
    tap_ok(rc == RTP_ETRUNC &&
               strstr(diag.msg, "FRAMELET: field 'cpu_ms' needs 4 bytes at offset 59"),
           "refuses a framelet cut in cpu_ms (%s)", diag.msg);
    plen = 63 + 1 - RTP_HEADER_SIZE;
    memcpy(enc + 8, &plen, 4);
    rc = rtp_msg_decode(enc, 63 + 1, &d, &diag);
    tap_ok(rc == RTP_ETRUNC && strstr(diag.msg, "field 'pixels' needs 4 bytes at offset 63"),
           "refuses a framelet cut in pixels (%s)", diag.msg);
    rc = rtp_msg_decode(enc, 3, &d, &diag);
    tap_ok(rc == RTP_ETRUNC && strstr(diag.msg, "header"), "refuses a 3-byte message (%s)",
           diag.msg);
}

/* Random byte mutations of valid messages: nothing may crash, and whatever
 * decodes must validate and re-encode. */
static void test_mutations(void)
{
    unsigned seed = 12345, decoded = 0, broken = 0;
    for (int round = 0; round < 20000; round++) {
        struct rtp_msg m, d;
        fill_sample(&m, round % NSAMPLES);
        size_t len;
        rtp_msg_encode(&m, enc, sizeof enc, &len, NULL);
        int flips = 1 + (int)(rand_r(&seed) % 4);
        for (int f = 0; f < flips; f++)
            enc[rand_r(&seed) % len] ^= (uint8_t)(1u << (rand_r(&seed) % 8));
        if (rtp_msg_decode(enc, len, &d, NULL) == 0) {
            decoded++;
            size_t len2;
            if (rtp_msg_encode(&d, enc2, sizeof enc2, &len2, NULL) != 0)
                broken++;
        }
    }
    tap_ok(broken == 0, "20000 mutated messages: %u decoded, all of them re-encode", decoded);
}

static void test_record(void)
{
    char path[256];
    snprintf(path, sizeof path, "%s/proto-%d.rtprec",
             getenv("RTP_TMP") ? getenv("RTP_TMP") : "/tmp", (int)getpid());
    struct rtp_diag diag = {""};
    struct rtp_rec_writer *w = rtp_rec_create(path, &diag);
    if (!tap_ok(w != NULL, "create %s (%s)", path, diag.msg))
        return;
    size_t lens[NSAMPLES];
    static uint8_t all[NSAMPLES][1 << 15];
    for (int i = 0; i < NSAMPLES; i++) {
        struct rtp_msg m;
        fill_sample(&m, i);
        rtp_msg_encode(&m, all[i], sizeof all[i], &lens[i], NULL);
        rtp_rec_write(w, (uint64_t)i * 1000, i % 2 ? RTP_REC_DIR_OUT : RTP_REC_DIR_IN,
                      i % 2 ? "out" : "framereq", all[i], lens[i], NULL);
    }
    tap_ok(access(path, F_OK) != 0, "no file under the final name before close");
    tap_ok(rtp_rec_close(&w, &diag) == 0 && w == NULL, "close renames the file");
    struct rtp_rec_reader *r = rtp_rec_open(path, &diag);
    int n = 0, same = 0;
    struct rtp_rec_entry e;
    int rc;
    while (r && (rc = rtp_rec_read(r, &e, &diag)) == 1) {
        if (e.len == lens[n] && memcmp(e.data, all[n], e.len) == 0 &&
            e.t_us == (uint64_t)n * 1000 && strcmp(e.channel, n % 2 ? "out" : "framereq") == 0)
            same++;
        n++;
    }
    tap_ok(n == NSAMPLES && same == NSAMPLES, "read back %d of %d entries intact", same, NSAMPLES);
    rtp_rec_free(&r);
    /* Truncate in the middle of the last entry. */
    FILE *f = fopen(path, "r+b");
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fclose(f);
    if (truncate(path, size - 5) != 0)
        perror("truncate");
    r = rtp_rec_open(path, &diag);
    while (r && (rc = rtp_rec_read(r, &e, &diag)) == 1)
        ;
    char last[32];
    snprintf(last, sizeof last, "entry %d:", NSAMPLES); /* counted from 1 */
    tap_ok(rc == RTP_ETRUNC && strstr(diag.msg, last), "truncated file: %s", diag.msg);
    rtp_rec_free(&r);
    f = fopen(path, "r+b");
    fwrite("XXXX", 1, 4, f);
    fclose(f);
    r = rtp_rec_open(path, &diag);
    tap_ok(r == NULL && strstr(diag.msg, "magic"), "bad magic: %s", diag.msg);
    unlink(path);
}

static void test_helpers(void)
{
    uint32_t d[3];
    float v[3];
    bool b;
    tap_ok(rtp_parse_dims3("512x256x128", d) == 0 && d[0] == 512 && d[2] == 128,
           "parse 512x256x128");
    tap_ok(rtp_parse_dims3("5x0x1", d) != 0 && rtp_parse_dims3("5x5", d) != 0 &&
               rtp_parse_dims3("5x5x5z", d) != 0,
           "dims refuse 0, missing and trailing parts");
    tap_ok(rtp_parse_vec3("1,-2.5,3e1", v) == 0 && v[1] == -2.5f && v[2] == 30, "parse a vector");
    tap_ok(rtp_parse_vec3("1,nan,3", v) != 0, "vector refuses nan");
    tap_ok(rtp_parse_bool("TRUE", &b) == 0 && b && rtp_parse_bool("off", &b) == 0 && !b &&
               rtp_parse_bool("maybe", &b) != 0,
           "parse booleans");
    {
        uint32_t u = 7;
        tap_ok(rtp_parse_u32("1", 1, 9, &u) == 0 && u == 1 && rtp_parse_u32("9", 1, 9, &u) == 0 &&
                   u == 9 && rtp_parse_u32("4294967295", 0, UINT32_MAX, &u) == 0 && u == UINT32_MAX,
               "parse u32 at the ends of its range");
        u = 7;
        tap_ok(rtp_parse_u32("0", 1, 9, &u) != 0 && rtp_parse_u32("10", 1, 9, &u) != 0 &&
                   rtp_parse_u32("", 0, 9, &u) != 0 &&
                   rtp_parse_u32("-1", 0, UINT32_MAX, &u) != 0 &&
                   rtp_parse_u32(" 5", 0, 9, &u) != 0 && rtp_parse_u32("+5", 0, 9, &u) != 0 &&
                   rtp_parse_u32("5ms", 0, 9, &u) != 0 &&
                   rtp_parse_u32("4294967296", 0, UINT32_MAX, &u) != 0 && u == 7,
               "u32 refuses out of range, empty, signs, spaces, suffixes and overflow, "
               "leaving the output alone");
    }
    tap_ok(strcmp(rtp_strerror(RTP_ETRUNC), "truncated") == 0 &&
               strcmp(rtp_strerror(0), "success") == 0 &&
               strcmp(rtp_strerror(-999), "unknown error") == 0,
           "strerror");
    tap_ok(rtp_shade_parse("curvature-raw") == RTP_SHADE_CURV_RAW &&
               rtp_shade_parse("bogus") == RTP_SHADE_UNKNOWN &&
               rtp_decomp_parse("object") == RTP_DECOMP_OBJECT,
           "enum names parse");
    /* every name generated from a list parses back to its value */
    bool names_ok = true;
    for (int i = 1; i < RTP_SHADE_COUNT; i++)
        names_ok &= (int)rtp_shade_parse(rtp_shade_name(i)) == i;
    for (int i = 1; i < RTP_ROLE_COUNT; i++)
        names_ok &= (int)rtp_role_parse(rtp_role_name(i)) == i;
    for (int i = 1; i < RTP_VOXEL_COUNT; i++)
        names_ok &=
            (int)rtp_voxel_parse(rtp_voxel_name(i)) == i && rtp_voxel_size((enum rtp_voxel)i) > 0;
    for (int i = 1; i < RTP_FILTER_COUNT; i++)
        names_ok &= (int)rtp_filter_parse(rtp_filter_name(i)) == i;
    for (int i = 1; i < RTP_DECOMP_COUNT; i++)
        names_ok &= (int)rtp_decomp_parse(rtp_decomp_name(i)) == i;
    for (int i = 1; i < RTP_REC_DIR_COUNT; i++)
        names_ok &= (int)rtp_rec_dir_parse(rtp_rec_dir_name(i)) == i;
    tap_ok(names_ok && strcmp(rtp_msg_type_name(RTP_MSG_FRAME_REQ), "FRAME_REQ") == 0 &&
               strcmp(rtp_xfer_name(RTP_XFER_INLINE), "inline") == 0 &&
               strcmp(rtp_voxel_name(0), "unknown") == 0 && !rtp_role_name(RTP_ROLE_COUNT) &&
               !rtp_rec_dir_name(-1) && rtp_voxel_size(RTP_VOXEL_F32) == 4 &&
               rtp_voxel_size(RTP_VOXEL_COUNT) == 0,
           "every enum name parses back; 0 is unknown, COUNT has none");
}

/* rtp_net_ctl_msg: one filler for every stage's HELLO, HEARTBEAT, BYE and
 * ERROR; what it fills encodes. */
static void test_ctl_msg(void)
{
    struct rtp_ctl c = {.role = RTP_ROLE_RAYCASTER, .rank = 3, .seq = 7};
    struct rtp_msg m;
    size_t len;
    bool coded = true;
    rtp_net_ctl_msg(&m, &c, RTP_MSG_HEARTBEAT, 0, NULL);
    coded &= rtp_msg_encode(&m, enc, sizeof enc, &len, NULL) == 0;
    uint64_t t0 = m.u.heartbeat.time_us;
    bool hb = m.type == RTP_MSG_HEARTBEAT && m.u.heartbeat.role == RTP_ROLE_RAYCASTER &&
              m.u.heartbeat.rank == 3 && m.u.heartbeat.seq == 7 && t0 > 0;
    rtp_net_ctl_msg(&m, &c, RTP_MSG_HEARTBEAT, 0, NULL);
    hb &= m.u.heartbeat.seq == 8 && c.seq == 9 && m.u.heartbeat.time_us >= t0;
    tap_ok(hb && coded, "ctl: HEARTBEAT carries role, rank, a rising seq and the time");
    rtp_net_ctl_msg(&m, &c, RTP_MSG_HELLO, 0, "rtp-raycaster");
    coded = rtp_msg_encode(&m, enc, sizeof enc, &len, NULL) == 0;
    bool hello = m.type == RTP_MSG_HELLO && m.u.hello.role == RTP_ROLE_RAYCASTER &&
                 m.u.hello.rank == 3 && m.u.hello.pid == (uint32_t)getpid() &&
                 strcmp(m.u.hello.text, "rtp-raycaster") == 0;
    rtp_net_ctl_msg(&m, &c, RTP_MSG_BYE, 0, "stopped");
    hello &= m.type == RTP_MSG_BYE && strcmp(m.u.hello.text, "stopped") == 0 && c.seq == 9;
    tap_ok(hello && coded, "ctl: HELLO and BYE carry role, rank, pid and text");
    rtp_net_ctl_msg(&m, &c, RTP_MSG_ERROR, RTP_EGL, "no context");
    coded = rtp_msg_encode(&m, enc, sizeof enc, &len, NULL) == 0;
    tap_ok(coded && m.type == RTP_MSG_ERROR && m.u.error.code == RTP_EGL &&
               m.u.error.role == RTP_ROLE_RAYCASTER && m.u.error.rank == 3 &&
               strcmp(m.u.error.text, "no context") == 0,
           "ctl: ERROR carries code, role, rank and text");
}

/* test-proto --write-corpus DIR: the sample messages as fuzz seeds. */
static int write_corpus(const char *dir)
{
    for (int i = 0; i < NSAMPLES; i++) {
        struct rtp_msg m;
        fill_sample(&m, i);
        size_t len;
        if (rtp_msg_encode(&m, enc, sizeof enc, &len, NULL))
            return 1;
        char path[512];
        snprintf(path, sizeof path, "%s/sample-%02d-%s", dir, i, rtp_msg_type_name(m.type));
        FILE *f = fopen(path, "wb");
        if (!f || fwrite(enc, 1, len, f) != len)
            return 1;
        fclose(f);
    }
    return 0;
}

int main(int argc, char **argv)
{
    for (size_t i = 0; i < sizeof pixels; i++)
        pixels[i] = (uint8_t)(i * 31 + 7);
    if (argc == 3 && strcmp(argv[1], "--write-corpus") == 0)
        return write_corpus(argv[2]);
    test_round_trips();
    test_malformed();
    test_mutations();
    test_record();
    test_helpers();
    test_ctl_msg();
    return tap_done();
}
