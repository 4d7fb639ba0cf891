/* tests/raycaster/rc_fixture: helpers shared by the ray-caster tests (see
 * rc_fixture.h): phantoms in served types, FRAME_REQs, bricks, reference
 * comparisons. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tests/raycaster/rc_fixture.h"

int rcf_make(struct rcf_vol *v, const struct rtp_phantom_desc *pd, enum rtp_voxel type)
{
    struct rtp_diag diag = {{0}};
    float *f;
    size_t n, vs = rtp_voxel_size(type);
    double maxv;
    memset(v, 0, sizeof *v);
    f = rtp_phantom_make(pd, &v->truth, &diag);
    if (!f) {
        fprintf(stderr, "phantom: %s\n", diag.msg);
        return -1;
    }
    v->type = type;
    for (int a = 0; a < 3; a++) {
        v->sizes[a] = v->truth.sizes[a];
        v->spacing[a] = (float)v->truth.spacing[a];
    }
    n = (size_t)v->sizes[0] * v->sizes[1] * v->sizes[2];
    v->vox = malloc(n * vs);
    v->norm = malloc(n * sizeof(float));
    if (!v->vox || !v->norm)
        return -1;
    if (rtp_phantom_convert(f, n, type, v->truth.lo, v->truth.hi, v->vox))
        return -1;
    maxv = type == RTP_VOXEL_U8    ? 255.0
           : type == RTP_VOXEL_U16 ? 65535.0
           : type == RTP_VOXEL_I16 ? 32767.0
                                   : 1.0;
    if (type == RTP_VOXEL_F32) {
        v->scale = 1.0;
        v->offset = 0.0;
    } else {
        v->scale = (v->truth.hi - v->truth.lo) / maxv;
        v->offset = v->truth.lo;
    }
    for (size_t i = 0; i < n; i++) {
        double s;
        switch (type) {
        case RTP_VOXEL_U8:
            s = ((uint8_t *)v->vox)[i] / 255.0;
            break;
        case RTP_VOXEL_U16:
            s = ((uint16_t *)v->vox)[i] / 65535.0;
            break;
        case RTP_VOXEL_I16:
            s = ((int16_t *)v->vox)[i];
            break;
        default:
            s = ((float *)v->vox)[i];
            break;
        }
        v->norm[i] = (float)s;
    }
    free(f);
    return 0;
}

void rcf_free(struct rcf_vol *v)
{
    free(v->vox);
    free(v->norm);
    memset(v, 0, sizeof *v);
}

int rcf_upload(struct rtp_rc *rc, const struct rcf_vol *v, const uint32_t origin[3],
               const uint32_t size[3], uint32_t ghost)
{
    uint32_t lo[3], hi[3], bs[3];
    size_t vs = rtp_voxel_size(v->type);
    for (int a = 0; a < 3; a++) {
        lo[a] = origin[a] > ghost ? origin[a] - ghost : 0;
        hi[a] = origin[a] + size[a] + ghost;
        if (hi[a] > v->sizes[a])
            hi[a] = v->sizes[a];
        bs[a] = hi[a] - lo[a];
    }
    const uint8_t *base =
        (const uint8_t *)v->vox +
        ((size_t)lo[2] * v->sizes[1] * v->sizes[0] + (size_t)lo[1] * v->sizes[0] + lo[0]) * vs;
    struct rtp_rc_brick b = {
        .voxels = base,
        .type = v->type,
        .stride_y = vs * v->sizes[0],
        .stride_z = vs * v->sizes[0] * v->sizes[1],
        .scale = v->scale,
        .offset = v->offset,
    };
    struct rtp_diag diag = {{0}};
    memcpy(b.origin, lo, sizeof b.origin);
    memcpy(b.size, bs, sizeof b.size);
    memcpy(b.inner_origin, origin, sizeof b.inner_origin);
    memcpy(b.inner_size, size, sizeof b.inner_size);
    memcpy(b.volume_sizes, v->sizes, sizeof b.volume_sizes);
    memcpy(b.spacing, v->spacing, sizeof b.spacing);
    int r = rtp_rc_upload(rc, &b, &diag);
    if (r)
        fprintf(stderr, "upload: %s\n", diag.msg);
    return r;
}

int rcf_upload_whole(struct rtp_rc *rc, const struct rcf_vol *v)
{
    uint32_t o[3] = {0, 0, 0};
    return rcf_upload(rc, v, o, v->sizes, 0);
}

void rcf_paste(const struct rtp_rc_out *out, uint32_t w, uint32_t h, uint8_t *bgr, float *depth,
               float *curv)
{
    size_t px = (size_t)w * h, fpx = (size_t)out->w * out->h;
    for (uint32_t l = 0; l < out->nlayers; l++) {
        uint8_t *b = bgr + l * px * 3;
        float *d = depth + l * px, *c = curv ? curv + l * px * 2 : NULL;
        memset(b, 0, px * 3);
        for (size_t i = 0; i < px; i++)
            d[i] = INFINITY;
        if (c)
            memset(c, 0, px * 2 * sizeof *c);
        for (uint32_t y = 0; y < out->h; y++) {
            size_t o = (size_t)(out->y + y) * w + out->x, i = l * fpx + (size_t)y * out->w;
            memcpy(b + o * 3, out->bgr + i * 3, (size_t)out->w * 3);
            memcpy(d + o, out->depth + i, (size_t)out->w * sizeof *d);
            if (c && out->has_curv)
                memcpy(c + o * 2, out->curv + i * 2, (size_t)out->w * 2 * sizeof *c);
        }
    }
}

double rcf_diag(const struct rcf_vol *v)
{
    double d2 = 0;
    for (int a = 0; a < 3; a++)
        d2 += pow(v->sizes[a] * (double)v->spacing[a], 2);
    return sqrt(d2);
}

void rcf_frame(struct rtp_frame_req *fr, const struct rcf_vol *v, uint32_t w, uint32_t h,
               const double dir[3], double dist, double iso, enum rtp_shade shade)
{
    double l = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    double diag = rcf_diag(v);
    memset(fr, 0, sizeof *fr);
    fr->frame_id = 1;
    for (int a = 0; a < 3; a++) {
        double c = 0.5 * v->sizes[a] * v->spacing[a];
        fr->center[a] = (float)c;
        fr->eye[a] = (float)(c + dir[a] / l * dist * diag);
    }
    /* up: z unless looking along z */
    if (fabs(dir[2]) / l > 0.9)
        fr->up[1] = 1.0f;
    else
        fr->up[2] = 1.0f;
    fr->fov_deg = 30.0f;
    fr->width = w;
    fr->height = h;
    rtp_frame_req_one_surface(fr, (float)iso);
    fr->nth = 1;
    fr->shade = (uint8_t)shade;
    fr->filter = RTP_FILTER_CUBIC;
    fr->decomp = RTP_DECOMP_SCREEN;
    fr->step = 0.5f;
    memcpy(fr->region_size, v->sizes, sizeof fr->region_size);
    fr->nassign = 1;
    fr->assign[0].rank = 0;
    fr->assign[0].box[2] = w;
    fr->assign[0].box[3] = h;
}

void rcf_compare(struct rcf_cmp *c, const uint8_t *bgr, const float *depth, const uint8_t *rbgr,
                 const float *rdepth, uint32_t n, double depth_tol, int chan_tol)
{
    memset(c, 0, sizeof *c);
    c->pixels = n;
    for (uint32_t i = 0; i < n; i++) {
        bool h1 = isfinite(depth[i]), h2 = isfinite(rdepth[i]);
        if (h1 != h2) {
            c->hit_mismatch++;
            continue;
        }
        if (h1) {
            double e = fabs((double)depth[i] - rdepth[i]);
            c->both++;
            if (e > c->depth_max)
                c->depth_max = e;
            if (e > depth_tol)
                c->depth_bad++;
        }
        for (int k = 0; k < 3; k++) {
            int e = abs((int)bgr[3 * i + k] - (int)rbgr[3 * i + k]);
            c->chan_total++;
            if (e > chan_tol)
                c->chan_bad++;
            if (e > c->chan_max)
                c->chan_max = e;
        }
    }
}

int rcf_ref(const struct rtp_frame_req *fr, const struct rcf_vol *v, const uint32_t *brick_box,
            uint32_t nlayers, uint8_t *bgr, float *depth, float *curv)
{
    return rcf_ref_surf(fr, v, brick_box, nlayers, bgr, depth, curv, NULL);
}

int rcf_ref_surf(const struct rtp_frame_req *fr, const struct rcf_vol *v, const uint32_t *brick_box,
                 uint32_t nlayers, uint8_t *bgr, float *depth, float *curv, uint8_t *surf)
{
    struct rtp_volume_info vi;
    struct rtp_ref_desc d;
    struct rtp_ref_volume rv;
    struct rtp_diag diag = {{0}};
    struct rtp_frame_req f2 = *fr;
    struct rtp_ref_pixel *px;
    int r;
    memset(&vi, 0, sizeof vi);
    vi.scale = v->scale;
    vi.offset = v->offset;
    vi.served_type = (uint8_t)v->type;
    vi.served_bits = v->type == RTP_VOXEL_U8 ? 8 : 16;
    if (v->type == RTP_VOXEL_I16) { /* ref divides by 2^bits-1: undo */
        vi.served_type = RTP_VOXEL_F32;
    }
    if (brick_box) {
        f2.decomp = RTP_DECOMP_OBJECT;
        f2.nassign = 1;
        f2.assign[0].rank = 0;
        memcpy(f2.assign[0].box, brick_box, 6 * sizeof(uint32_t));
    } else {
        f2.decomp = RTP_DECOMP_SCREEN;
    }
    if ((r = rtp_ref_desc_from_frame_req(&d, &f2, &vi, 0, &diag))) {
        fprintf(stderr, "ref: %s\n", diag.msg);
        return r;
    }
    memset(&rv, 0, sizeof rv);
    rv.data = v->norm;
    memcpy(rv.sizes, v->sizes, sizeof rv.sizes);
    for (int a = 0; a < 3; a++)
        rv.spacing[a] = v->spacing[a];
    px = calloc((size_t)fr->width * fr->height, sizeof *px);
    if (!px)
        return RTP_ENOMEM;
    r = rtp_ref_render(&d, &rv, px, &diag);
    if (r)
        fprintf(stderr, "ref: %s\n", diag.msg);
    else
        rtp_ref_layers_surf(&d, px, nlayers, bgr, depth, curv, surf);
    free(px);
    return r;
}

struct rtp_rc *rcf_rc(bool count_fetches)
{
    struct rtp_rc_desc d;
    struct rtp_diag diag = {{0}};
    struct rtp_rc *rc;
    memset(&d, 0, sizeof d);
    d.count_fetches = count_fetches;
    rc = rtp_rc_create(&d, &diag);
    if (!rc) {
        printf("not ok - renderer created: %s\n", diag.msg);
        exit(1);
    }
    return rc;
}
