/* raycaster/render: the in-process renderer (rtp_rc_*): owns the GL context,
 * the layer render targets and the output buffers; turns a FRAME_REQ and an
 * assignment into one framelet's pixels using the rooms of render_int.h
 * (programs, the uploaded brick, the proxy pass). */
#include <assert.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/render_int.h"

/* rows per glReadPixels band */
#define RB_ROWS 32u
/* skip-grid block edge: 3 measured fastest on the head phantom (2: more
 * skip iterations, 4 and 8: thicker active shells around the surface) */
#define RC_DEFAULT_BLOCK 3u

void rtp_rc_set_count(struct rtp_rc *rc, bool on)
{
    assert(rc);
    rc->desc.count_fetches = on;
}

void rtp_rc_set_proxy(struct rtp_rc *rc, bool on)
{
    assert(rc);
    rc->no_proxy = !on;
}

const char *rtp_rc_texture_format(const struct rtp_rc *rc)
{
    assert(rc);
    return rc->fmt ? rc->fmt : "none";
}

/* The desc with every zero field that has a default resolved. */
static struct rtp_rc_desc desc_defaults(const struct rtp_rc_desc *desc)
{
    struct rtp_rc_desc d = *desc;
    if (d.block == 0)
        d.block = RC_DEFAULT_BLOCK;
    return d;
}

struct rtp_rc *rtp_rc_create(const struct rtp_rc_desc *desc, struct rtp_diag *diag)
{
    assert(desc);
    struct rtp_rc *rc = calloc(1, sizeof *rc);
    struct rtp_gl *gl;
    if (!rc) {
        rtp_diag_set(diag, RTP_ENOMEM, "raycaster: out of memory");
        return NULL;
    }
    rc->desc = desc_defaults(desc);
    rc->ctx = rtp_ctx_create(&rc->desc.ctx, diag);
    if (!rc->ctx)
        goto out_free;
    if (rtp_gl_load(&rc->gl, rc->ctx, diag))
        goto out_ctx;
    gl = &rc->gl;
    /* the usual variant now; the others on first use */
    if (!rtp_rc_prog_get(rc, V_CUBIC | V_SKIP | V_PROXY | V_WHOLE | V_ONE, diag) ||
        rtp_rc_prog_build(rc, "proxy.vert", "proxy.frag", 0, &rc->proxy, diag))
        goto out_ctx;
    gl->GenVertexArrays(1, &rc->vao);
    gl->GenTextures(1, &rc->vol_tex);
    /* the 64-tap sums at the hit read single texels: through a nearest
     * sampler at texel centres they cost 0.55 of texelFetch on llvmpipe
     * (its integer fetch path) and read the same values */
    gl->GenSamplers(1, &rc->vol_nearest);
    gl->SamplerParameteri(rc->vol_nearest, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->SamplerParameteri(rc->vol_nearest, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    gl->SamplerParameteri(rc->vol_nearest, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    gl->SamplerParameteri(rc->vol_nearest, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    gl->SamplerParameteri(rc->vol_nearest, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
    gl->BindSampler(5, rc->vol_nearest);
    gl->GenTextures(1, &rc->grid_tex);
    gl->GenTextures(1, &rc->lip_tex);
    gl->GenFramebuffers(1, &rc->fbo);
    gl->GenTextures(1, &rc->quad_tex);
    gl->GenTextures(1, &rc->cull_tex);
    gl->Disable(GL_DEPTH_TEST);
    gl->Disable(GL_BLEND);
    gl->Disable(GL_DITHER);
    return rc;
out_ctx:
    rtp_ctx_destroy(&rc->ctx);
out_free:
    free(rc);
    return NULL;
}

void rtp_rc_destroy(struct rtp_rc **rcp)
{
    struct rtp_rc *rc;
    if (!rcp || !*rcp)
        return;
    rc = *rcp;
    if (rc->ctx && rtp_ctx_make_current(rc->ctx) == 0) {
        struct rtp_gl *gl = &rc->gl;
        if (rc->fb_layers)
            gl->DeleteRenderbuffers((GLsizei)rc->fb_layers, rc->rb);
        gl->DeleteFramebuffers(1, &rc->fbo);
        gl->DeleteFramebuffers(1, &rc->rej_fbo);
        gl->DeleteTextures(1, &rc->vol_tex);
        gl->DeleteSamplers(1, &rc->vol_nearest);
        gl->DeleteTextures(1, &rc->grid_tex);
        gl->DeleteTextures(1, &rc->lip_tex);
        gl->DeleteVertexArrays(1, &rc->vao);
        gl->DeleteBuffers(1, &rc->face_ibo);
        gl->DeleteTextures(1, &rc->quad_tex);
        gl->DeleteTextures(1, &rc->cull_tex);
        rtp_rc_dtarget_free(rc, &rc->px);
        rtp_rc_occ_free(rc);
        rtp_rc_prog_free(rc);
    }
    rtp_ctx_destroy(&rc->ctx);
    rtp_skip_free(&rc->skip);
    free(rc->conv);
    free(rc->quads);
    free(rc->qrow);
    free(rc->cull);
    free(rc->run_col);
    free(rc->rbuf);
    free(rc->bgr);
    free(rc->depth);
    free(rc->curv);
    free(rc->surf);
    free(rc);
    *rcp = NULL;
}

/* The layer render targets (RGBA32UI renderbuffers on rc->fbo), the
 * readback band and the framelet buffers grow to w x h x nlayers. */
static int ensure_targets(struct rtp_rc *rc, uint32_t w, uint32_t h, uint32_t nlayers,
                          struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    size_t px = (size_t)w * h;
    if (w > rc->fb_w || h > rc->fb_h || nlayers > rc->fb_layers) {
        uint32_t nw = w > rc->fb_w ? w : rc->fb_w;
        uint32_t nh = h > rc->fb_h ? h : rc->fb_h;
        uint32_t nl = nlayers > rc->fb_layers ? nlayers : rc->fb_layers;
        if (rc->fb_layers)
            gl->DeleteRenderbuffers((GLsizei)rc->fb_layers, rc->rb);
        gl->GenRenderbuffers((GLsizei)nl, rc->rb);
        gl->BindFramebuffer(GL_FRAMEBUFFER, rc->fbo);
        for (uint32_t l = 0; l < nl; l++) {
            gl->BindRenderbuffer(GL_RENDERBUFFER, rc->rb[l]);
            gl->RenderbufferStorage(GL_RENDERBUFFER, GL_RGBA32UI, (GLsizei)nw, (GLsizei)nh);
            gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0 + l, GL_RENDERBUFFER,
                                        rc->rb[l]);
        }
        rc->fb_w = nw;
        rc->fb_h = nh;
        rc->fb_layers = nl;
        if (gl->CheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
            return rtp_diag_set(diag, RTP_EGL, "render targets %ux%u x%u incomplete", nw, nh, nl);
    }
    if (rtp_grow((void **)&rc->rbuf, &rc->rbuf_cap, (size_t)w * (h < RB_ROWS ? h : RB_ROWS) * 16))
        return rtp_diag_set(diag, RTP_ENOMEM, "readback buffer: out of memory");
    if (px * nlayers > rc->out_pixels) {
        size_t n = px * nlayers;
        uint8_t *b = realloc(rc->bgr, n * 3);
        if (b)
            rc->bgr = b;
        float *d = realloc(rc->depth, n * sizeof(float));
        if (d)
            rc->depth = d;
        float *c = realloc(rc->curv, n * 2 * sizeof(float));
        if (c)
            rc->curv = c;
        uint8_t *sf = realloc(rc->surf, n);
        if (sf)
            rc->surf = sf;
        if (!b || !d || !c || !sf)
            return rtp_diag_set(diag, RTP_ENOMEM, "framelet buffers: out of memory");
        rc->out_pixels = n;
    }
    return 0;
}

static void cross(const double a[3], const double b[3], double o[3])
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static bool normalize(double v[3])
{
    double l = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(l > 0.0) || !isfinite(l))
        return false;
    for (int i = 0; i < 3; i++)
        v[i] /= l;
    return true;
}

/* One frame's geometry: the camera, the tile, the layers, and per axis the
 * region, the brick's box and the owned (half-open) box in world units. */
struct geom {
    struct rtp_rc_view view; /* eye, forward, image-plane axes */
    uint32_t x, y, w, h;     /* the tile rendered */
    uint32_t nlayers, first; /* layers carried, first hit counted */
    float rlo[3], rhi[3];    /* the region */
    float blo[3], bhi[3];    /* the brick's (owned) box */
    float olo[3], ohi[3];    /* owned box in voxels; +-1e30 at the region's faces */
    float isp[3];            /* 1 / spacing */
    double diag2, dist, rho; /* region diagonal^2; eye to its centre; its radius */
    double iso_tex;          /* the isovalue in texture units */
    float rgb[3];            /* its Phong base colour */
    struct rtp_surf_set ss;  /* the surfaces shown */
    bool multi;              /* several (or translucent): 8 tagged layers */
    uint32_t nsurf;          /* multi: shown surfaces, by texture value ascending */
    float isos_tex[RTP_SURF_MAX], alpha[RTP_SURF_MAX], srgb[RTP_SURF_MAX][3];
    int sidx[RTP_SURF_MAX];
    bool whole;       /* the owned box is the whole region */
    bool footprint;   /* object space, a brick: the tile is its footprint */
    bool empty;       /* nothing to render: a 0x0 framelet */
    uint32_t obox[6]; /* owned box, voxels: origin, size */
};

/* The tile and layers of req for this rank's assign (or the whole image). */
static void frame_tile(const struct rtp_frame_req *req, const struct rtp_assign *assign,
                       struct geom *g)
{
    g->x = g->y = 0;
    g->w = req->width;
    g->h = req->height;
    if (g->multi) {
        /* the first RTP_HITS_MAX crossings, nth stripped in the blend */
        g->nlayers = RTP_HITS_MAX;
        g->first = 1;
    } else if (req->decomp == RTP_DECOMP_OBJECT) {
        g->nlayers = req->nth;
        g->first = 1;
        return;
    } else {
        g->nlayers = 1;
        g->first = req->nth;
    }
    if (assign && req->decomp != RTP_DECOMP_OBJECT) {
        g->x = assign->box[0];
        g->y = assign->box[1];
        g->w = assign->box[2];
        g->h = assign->box[3];
        /* rtp_msg_validate checks req's own tiles; an assign from elsewhere
         * is the caller's to get right */
        assert(g->w > 0 && g->h > 0 && g->x < req->width && g->y < req->height &&
               g->w <= req->width - g->x && g->h <= req->height - g->y);
    }
}

/* The camera basis: unit forward f, right r, up u; ra and ua span the image
 * plane at distance 1 (half the field of view, the aspect on ra). */
static void frame_camera(const struct rtp_frame_req *req, struct geom *g)
{
    struct rtp_rc_view *v = &g->view;
    double up[3], r[3], u[3], a, aspect;
    for (int i = 0; i < 3; i++) {
        v->eye[i] = req->eye[i];
        v->f[i] = (double)req->center[i] - req->eye[i];
        up[i] = req->up[i];
    }
    /* rtp_msg_validate saw eye != center and up not parallel to the view */
    bool basis = normalize(v->f);
    cross(v->f, up, r);
    basis = normalize(r) && basis;
    assert(basis);
    (void)basis;
    cross(r, v->f, u);
    a = tan(req->fov_deg * M_PI / 360.0);
    aspect = (double)req->width / req->height;
    for (int i = 0; i < 3; i++) {
        v->ra[i] = r[i] * aspect * a;
        v->ua[i] = u[i] * a;
    }
}

/* Per axis: the region (which must lie in the volume), the brick's box
 * clipped to it (which the uploaded brick must hold), and the owned box. */
static int frame_boxes(const struct rtp_rc *rc, const struct rtp_frame_req *req,
                       const struct rtp_assign *assign, struct geom *g, struct rtp_diag *diag)
{
    bool object = req->decomp == RTP_DECOMP_OBJECT;
    double m[3];
    g->diag2 = 0.0;
    for (int i = 0; i < 3; i++) {
        uint32_t ro = req->region_origin[i], rs = req->region_size[i];
        double s = rc->spacing[i];
        uint32_t bo, bs;
        if (rs == 0 || ro + rs > rc->vsizes[i])
            return rtp_diag_set(diag, RTP_ERANGE,
                                "frame %llu: region axis %d %u+%u outside volume %u",
                                (unsigned long long)req->frame_id, i, ro, rs, rc->vsizes[i]);
        if (object && assign) {
            bo = assign->box[i];
            bs = assign->box[3 + i];
        } else if (object) {
            bo = rc->ilo[i];
            bs = rc->isize[i];
        } else {
            bo = ro;
            bs = rs;
        }
        if (bo < ro)
            bs = bo + bs > ro ? bo + bs - ro : 0, bo = ro;
        if (bo + bs > ro + rs)
            bs = bo < ro + rs ? ro + rs - bo : 0;
        if (bs == 0)
            return rtp_diag_set(diag, RTP_ERANGE, "frame %llu: brick axis %d outside region %u+%u",
                                (unsigned long long)req->frame_id, i, ro, rs);
        if (bo < rc->dlo[i] || bo + bs > rc->dlo[i] + rc->dsize[i])
            return rtp_diag_set(diag, RTP_ERANGE,
                                "frame %llu: axis %d needs voxels %u+%u but the brick "
                                "holds %u+%u",
                                (unsigned long long)req->frame_id, i, bo, bs, rc->dlo[i],
                                rc->dsize[i]);
        g->rlo[i] = (float)(ro * s);
        g->rhi[i] = (float)((ro + rs) * s);
        g->blo[i] = (float)(bo * s);
        g->bhi[i] = (float)((bo + bs) * s);
        g->obox[i] = bo;
        g->obox[3 + i] = bs;
        g->olo[i] = bo == ro ? -1e30f : (float)bo;
        g->ohi[i] = bo + bs == ro + rs ? 1e30f : (float)(bo + bs);
        g->isp[i] = (float)(1.0 / s);
        m[i] = 0.5 * (g->rlo[i] + (double)g->rhi[i]);
        g->diag2 += ((double)g->rhi[i] - g->rlo[i]) * ((double)g->rhi[i] - g->rlo[i]);
    }
    const double *eye = g->view.eye;
    g->rho = 0.5 * sqrt(g->diag2);
    g->dist = sqrt((m[0] - eye[0]) * (m[0] - eye[0]) + (m[1] - eye[1]) * (m[1] - eye[1]) +
                   (m[2] - eye[2]) * (m[2] - eye[2]));
    g->whole = true;
    for (int i = 0; i < 3; i++)
        g->whole = g->whole && g->olo[i] == -1e30f && g->ohi[i] == 1e30f;
    return 0;
}

/* Object space, a brick: the tile is the footprint of its owned box (no
 * ghosts); a box no ray reaches makes the frame empty. Pixels outside the
 * footprint would carry no owned hit, and a pixel's ray does not depend on
 * the tile, so the merged picture is the whole-image one. */
static void frame_footprint(const struct rtp_rc *rc, const struct rtp_frame_req *req,
                            struct geom *g)
{
    double lo[3], hi[3];
    uint32_t rect[4];
    for (int i = 0; i < 3; i++) {
        lo[i] = (double)g->obox[i] * rc->spacing[i];
        hi[i] = ((double)g->obox[i] + g->obox[3 + i]) * rc->spacing[i];
    }
    g->footprint = true;
    g->empty = rtp_rc_footprint(req, lo, hi, rect) == RTP_RC_FOOT_NONE;
    g->x = rect[0];
    g->y = rect[1];
    g->w = rect[2];
    g->h = rect[3];
}

/* The frame's geometry from req (validated) and the uploaded brick. */
static int frame_geometry(const struct rtp_rc *rc, const struct rtp_frame_req *req,
                          const struct rtp_assign *assign, struct geom *g, struct rtp_diag *diag)
{
    int r;
    rtp_frame_req_surfaces(req, &g->ss);
    g->multi = g->ss.multi;
    frame_tile(req, assign, g);
    frame_camera(req, g);
    if ((r = frame_boxes(rc, req, assign, g, diag)))
        return r;
    if (req->decomp == RTP_DECOMP_OBJECT && assign)
        frame_footprint(rc, req, g);
    const struct rtp_surface *s0 = &req->surf[g->ss.n ? g->ss.index[0] : 0];
    g->iso_tex = ((s0->iso - rc->offset) / rc->scale) * rc->norm;
    memcpy(g->rgb, s0->rgb, sizeof g->rgb);
    g->nsurf = g->multi ? g->ss.n : 0;
    for (uint32_t i = 0; i < g->nsurf; i++) {
        /* by texture value: a negative scale reverses the data's order */
        const struct rtp_surface *s = &req->surf[g->ss.index[i]];
        float v = (float)(((s->iso - rc->offset) / rc->scale) * rc->norm);
        uint32_t k = i;
        while (k > 0 && g->isos_tex[k - 1] > v) {
            g->isos_tex[k] = g->isos_tex[k - 1];
            g->alpha[k] = g->alpha[k - 1];
            g->sidx[k] = g->sidx[k - 1];
            memcpy(g->srgb[k], g->srgb[k - 1], sizeof g->srgb[k]);
            k--;
        }
        g->isos_tex[k] = v;
        g->alpha[k] = s->opacity;
        g->sidx[k] = g->ss.index[i];
        memcpy(g->srgb[k], s->rgb, sizeof g->srgb[k]);
    }
    return 0;
}

/* With the grid classified for this isovalue: whether a skip block the
 * owned box touches (widened by a hundredth of a voxel, for samples that
 * rounding puts a hair outside) is not below it, and the box of those
 * blocks' extent clipped to that widened box into lo, hi (voxels). A
 * crossing needs a sample at or above the isovalue inside the owned box,
 * and such a sample lies in a block that is not below, so the brick owns
 * no hit outside lo..hi, and none at all without such a block. (A brick
 * above the isovalue can: its first sample after a neighbour's below one.) */
static bool owned_active(const struct rtp_rc *rc, const struct geom *g, double lo[3], double hi[3])
{
    const struct rtp_skip *sk = &rc->skip;
    uint32_t b0[3], b1[3], m0[3], m1[3] = {0, 0, 0};
    double olo[3], ohi[3];
    for (int i = 0; i < 3; i++) {
        olo[i] = (double)g->obox[i] - 0.01 - rc->dlo[i];
        ohi[i] = (double)g->obox[i] + g->obox[3 + i] + 0.01 - rc->dlo[i];
        double n = sk->dims[i] - 1.0;
        b0[i] = (uint32_t)fmin(fmax(floor(olo[i] / sk->block), 0.0), n);
        b1[i] = (uint32_t)fmin(fmax(floor(ohi[i] / sk->block), 0.0), n);
        m0[i] = UINT32_MAX;
    }
    /* each row from both ends: its first and last block not below */
    for (uint32_t z = b0[2]; z <= b1[2]; z++)
        for (uint32_t y = b0[1]; y <= b1[1]; y++) {
            const uint8_t *c = sk->cells + ((size_t)z * sk->dims[1] + y) * sk->dims[0];
            uint32_t x0 = b0[0], x1 = b1[0];
            while (x0 <= x1 && (c[x0] & 3u) == RTP_SKIP_BELOW)
                x0++;
            if (x0 > x1)
                continue;
            while ((c[x1] & 3u) == RTP_SKIP_BELOW)
                x1--;
            const uint32_t lo_b[3] = {x0, y, z}, hi_b[3] = {x1, y, z};
            for (int i = 0; i < 3; i++) {
                m0[i] = lo_b[i] < m0[i] ? lo_b[i] : m0[i];
                m1[i] = hi_b[i] > m1[i] ? hi_b[i] : m1[i];
            }
        }
    if (m0[0] == UINT32_MAX)
        return false;
    for (int i = 0; i < 3; i++) {
        lo[i] = fmax((double)m0[i] * sk->block, olo[i]) + rc->dlo[i];
        hi[i] = fmin(((double)m1[i] + 1.0) * sk->block, ohi[i]) + rc->dlo[i];
    }
    return true;
}

/* Object space, skipping: the footprint cut to that of the owned box's
 * blocks that are not below the isovalue (owned_active), or an empty frame
 * without one. Pixels outside it carry no owned hit, as
 * outside the box's (frame_footprint). Returns whether the frame is empty. */
static bool active_footprint(const struct rtp_rc *rc, const struct rtp_frame_req *req,
                             struct geom *g)
{
    double lo[3], hi[3];
    uint32_t rect[4];
    if (!owned_active(rc, g, lo, hi))
        return true;
    for (int i = 0; i < 3; i++) {
        lo[i] *= rc->spacing[i];
        hi[i] *= rc->spacing[i];
    }
    if (rtp_rc_footprint(req, lo, hi, rect) == RTP_RC_FOOT_NONE)
        return true;
    /* both rectangles hold every pixel with an owned hit, so their
     * intersection does (the eye inside one box makes its rectangle the
     * whole image) */
    uint32_t x0 = rect[0] > g->x ? rect[0] : g->x, y0 = rect[1] > g->y ? rect[1] : g->y;
    uint32_t x1 = rect[0] + rect[2] < g->x + g->w ? rect[0] + rect[2] : g->x + g->w;
    uint32_t y1 = rect[1] + rect[3] < g->y + g->h ? rect[1] + rect[3] : g->y + g->h;
    if (x0 >= x1 || y0 >= y1)
        return true;
    g->x = x0;
    g->y = y0;
    g->w = x1 - x0;
    g->h = y1 - y0;
    return false;
}

/* Skipping: the proxy pass over the tile (timed into *ms_proxy), the grid
 * already classified for the isovalue; *proxy says whether it drew. */
static int skip_pass(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                     bool skip, bool *proxy, double *ms_proxy, struct rtp_diag *diag)
{
    int r;
    *proxy = false;
    uint64_t t0 = rtp_now_us();
    if (skip && (r = rtp_rc_proxy_draw(rc, &g->view, req, g->x, g->y, g->w, g->h, proxy, diag)))
        return r;
    *ms_proxy = rtp_rc_ms_since(t0);
    return 0;
}

/* Whether the occluder pass may cull this framelet: object space (a
 * footprint), one opaque surface, the first crossing, culling on and the
 * loader's grid at hand. A frame of several surfaces or the n-th crossing
 * is not culled: a rear brick's hit may show there. */
static bool cullable(const struct rtp_rc *rc, const struct geom *g)
{
    return g->footprint && !g->multi && g->nlayers == 1 && g->first == 1 &&
           !rc->desc.count_fetches && !rc->no_occ && rc->occ_have;
}

/* The occluder pass over the footprint where cullable (timed into
 * out->ms_occ); *occ says whether it drew, *margin is the shader's. */
static int occ_pass(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                    bool *occ, float *margin, struct rtp_rc_out *out, struct rtp_diag *diag)
{
    *occ = false;
    *margin = 0.0f;
    if (!cullable(rc, g))
        return 0;
    uint64_t t0 = rtp_now_us();
    uint32_t region[6];
    memcpy(region, req->region_origin, 12);
    memcpy(region + 3, req->region_size, 12);
    int r = rtp_rc_occ_draw(rc, &g->view, req, (float)g->iso_tex, region, g->obox, g->x, g->y, g->w,
                            g->h, occ, margin, &out->occ_faces, diag);
    out->ms_occ = rtp_rc_ms_since(t0);
    return r;
}

static unsigned variant_of(const struct rtp_rc *rc, const struct rtp_frame_req *req,
                           const struct geom *g, bool skip, bool proxy, bool occ)
{
    return (occ ? V_OCC : 0) | (req->filter != RTP_FILTER_TRILINEAR ? V_CUBIC : 0) |
           (skip ? V_SKIP : 0) | (proxy ? V_PROXY : 0) | (g->whole ? V_WHOLE : 0) |
           (req->shade >= RTP_SHADE_CURV_MEAN ? V_HESS : 0) |
           (rc->desc.count_fetches ? V_COUNT : 0) | (g->nlayers == 1 ? V_ONE : 0) |
           (g->multi ? V_MULTI : 0);
}

static void set_uniforms(struct rtp_rc *rc, const struct prog *pg, const struct rtp_frame_req *req,
                         const struct geom *g)
{
    struct rtp_gl *gl = &rc->gl;
    const struct rtp_rc_view *v = &g->view;
    gl->UseProgram(pg->id);
    gl->Uniform3f(pg->u.u_eye, (float)v->eye[0], (float)v->eye[1], (float)v->eye[2]);
    gl->Uniform3f(pg->u.u_f, (float)v->f[0], (float)v->f[1], (float)v->f[2]);
    gl->Uniform3f(pg->u.u_ra, (float)v->ra[0], (float)v->ra[1], (float)v->ra[2]);
    gl->Uniform3f(pg->u.u_ua, (float)v->ua[0], (float)v->ua[1], (float)v->ua[2]);
    gl->Uniform2i(pg->u.u_img, (GLint)req->width, (GLint)req->height);
    gl->Uniform2i(pg->u.u_tile, (GLint)g->x, (GLint)g->y);
    gl->Uniform3f(pg->u.u_rlo, g->rlo[0], g->rlo[1], g->rlo[2]);
    gl->Uniform3f(pg->u.u_rhi, g->rhi[0], g->rhi[1], g->rhi[2]);
    gl->Uniform3f(pg->u.u_blo, g->blo[0], g->blo[1], g->blo[2]);
    gl->Uniform3f(pg->u.u_bhi, g->bhi[0], g->bhi[1], g->bhi[2]);
    gl->Uniform3f(pg->u.u_olo, g->olo[0], g->olo[1], g->olo[2]);
    gl->Uniform3f(pg->u.u_ohi, g->ohi[0], g->ohi[1], g->ohi[2]);
    gl->Uniform3f(pg->u.u_isp, g->isp[0], g->isp[1], g->isp[2]);
    gl->Uniform3f(pg->u.u_dlo, (float)rc->dlo[0], (float)rc->dlo[1], (float)rc->dlo[2]);
    gl->Uniform3f(pg->u.u_inv_dsize, 1.0f / (float)rc->dsize[0], 1.0f / (float)rc->dsize[1],
                  1.0f / (float)rc->dsize[2]);
    gl->Uniform1f(pg->u.u_step, req->step);
    gl->Uniform1f(pg->u.u_iso, (float)g->iso_tex);
    gl->Uniform1i(pg->u.u_first, (GLint)g->first);
    gl->Uniform1i(pg->u.u_nlayers, (GLint)g->nlayers);
    gl->Uniform1i(pg->u.u_shade, req->shade);
    gl->Uniform1i(pg->u.u_vol, 0);
    gl->Uniform1i(pg->u.u_voln, 5);
    gl->Uniform1i(pg->u.u_grid, 1);
    gl->Uniform1i(pg->u.u_lip, 2);
    gl->Uniform1i(pg->u.u_proxy, 3);
    gl->Uniform3i(pg->u.u_gdim, (GLint)rc->skip.dims[0], (GLint)rc->skip.dims[1],
                  (GLint)rc->skip.dims[2]);
    gl->Uniform3f(pg->u.u_igdim, 1.0f / (float)rc->skip.dims[0], 1.0f / (float)rc->skip.dims[1],
                  1.0f / (float)rc->skip.dims[2]);
    gl->Uniform1f(pg->u.u_block, (float)rc->skip.block);
    gl->Uniform1f(pg->u.u_iblock, 1.0f / (float)rc->skip.block);
    gl->Uniform3f(pg->u.u_sp, rc->spacing[0], rc->spacing[1], rc->spacing[2]);
    gl->Uniform1f(pg->u.u_D, (float)(0.1 * sqrt(g->diag2)));
    gl->Uniform1f(pg->u.u_near, (float)fmax(g->dist - g->rho, 0.0));
    gl->Uniform1f(pg->u.u_far, (float)(g->dist + g->rho));
    float rgb[RTP_SURF_MAX][3] = {{0}}, isos[4], alpha[4] = {0};
    int sidx[4] = {0};
    memcpy(rgb[0], g->rgb, sizeof rgb[0]);
    for (uint32_t i = 0; i < RTP_SURF_MAX; i++) {
        isos[i] = i < g->nsurf ? g->isos_tex[i] : 3e38f; /* never crossed */
        if (i < g->nsurf) {
            memcpy(rgb[i], g->srgb[i], sizeof rgb[i]);
            alpha[i] = g->alpha[i];
            sidx[i] = g->sidx[i];
        }
    }
    gl->Uniform3fv(pg->u.u_rgb, RTP_SURF_MAX, &rgb[0][0]);
    gl->Uniform4fv(pg->u.u_isos, 1, isos);
    gl->Uniform4fv(pg->u.u_alpha, 1, alpha);
    gl->Uniform4iv(pg->u.u_sidx, 1, sidx);
    gl->Uniform1i(pg->u.u_nsurf, (GLint)g->nsurf);
    gl->Uniform1i(pg->u.u_nth, (GLint)req->nth);
    gl->Uniform1i(pg->u.u_occ, 6);
}

/* Early rejection: the proxy pass left depth < 1 exactly where it wrote
 * a face distance; elsewhere the shader would discard anyway, so the
 * full-screen triangle (at depth 1) passes GREATER only there and llvmpipe
 * skips the shader for 4x4 blocks without a face (not with the fetch
 * counter, which writes every pixel). */
static bool early_z(const struct rtp_rc *rc, bool proxy)
{
    return proxy && !rc->desc.count_fetches &&
           !(rc->desc.defines && strstr(rc->desc.defines, "RTP_NO_EARLYZ"));
}

/* The reject pass (shaders/reject.frag) after the occluder pass: the
 * pixels whose ray the occluder or the proxy lets raycast.frag leave at
 * once get depth 1, so early z rejects them too. Not with RTP_STATS, whose
 * rays count the culled ones. Its time goes to out->ms_occ. */
static int reject_pass(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                       float margin, struct rtp_rc_out *out, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    int r;
    if (rc->desc.defines && strstr(rc->desc.defines, "RTP_STATS"))
        return 0;
    uint64_t t0 = rtp_now_us();
    if (!rc->rej_prog.id &&
        (r = rtp_rc_prog_build(rc, "fullscreen.vert", "reject.frag", 0, &rc->rej_prog, diag)))
        return r;
    if (!rc->rej_fbo) {
        const GLenum none = GL_NONE;
        gl->GenFramebuffers(1, &rc->rej_fbo);
        gl->BindFramebuffer(GL_FRAMEBUFFER, rc->rej_fbo);
        gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER,
                                    rc->px.depth);
        gl->DrawBuffers(1, &none);
        if (gl->CheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
            return rtp_diag_set(diag, RTP_EGL, "reject target incomplete");
    }
    set_uniforms(rc, &rc->rej_prog, req, g);
    gl->Uniform1f(rc->rej_prog.u.u_occ_margin, margin);
    gl->ActiveTexture(GL_TEXTURE3);
    gl->BindTexture(GL_TEXTURE_2D, rc->px.tex);
    gl->ActiveTexture(GL_TEXTURE6);
    gl->BindTexture(GL_TEXTURE_2D, rc->occt.tex);
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindFramebuffer(GL_FRAMEBUFFER, rc->rej_fbo);
    gl->Viewport(0, 0, (GLsizei)g->w, (GLsizei)g->h);
    gl->BindVertexArray(rc->vao);
    /* the triangle lies at depth 1: GREATER runs the shader only where
     * the proxy wrote a face, and a pixel it keeps gets depth 1 */
    gl->Enable(GL_DEPTH_TEST);
    gl->DepthFunc(GL_GREATER);
    gl->DepthMask(GL_TRUE);
    gl->DrawArrays(GL_TRIANGLES, 0, 3);
    gl->Disable(GL_DEPTH_TEST);
    out->ms_occ += rtp_rc_ms_since(t0);
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "frame %llu: reject pass failed",
                            (unsigned long long)req->frame_id);
    return 0;
}

/* The first frame a brick may be culled draws the occluder and reject
 * passes once, a pixel each, before the proxy pass (which clears what they
 * wrote): llvmpipe compiles a program's fragment code at its first draw,
 * and a rank whose brick first met occluder faces mid-orbit paid 12-18 ms
 * of the two at that frame (the head at 4 ranks, frame 3: 30-32 ms CPU
 * against 17), which the balance then learnt as the brick's cost. */
static int warm_culling(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                        struct rtp_diag *diag)
{
    int r;
    if (rc->occ_warm || !cullable(rc, g) || rc->nquads == 0)
        return 0;
    rc->occ_warm = true;
    if ((r = rtp_rc_dtarget_grow(rc, &rc->px, 3, req->width, req->height, "proxy", diag)) ||
        (r = rtp_rc_occ_ready(rc, req, diag)))
        return r;
    /* one face of the proxy's list through the occluder's program */
    const GLfloat m[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    const struct rtp_rc_faces f = {
        .prog = &rc->occ_prog,
        .quads = rc->quad_tex,
        .nfaces = 1,
        .gdim = rc->skip.dims,
        .block = (float)rc->skip.block,
        .vrlo = {-1e30f, -1e30f, -1e30f},
        .vrhi = {1e30f, 1e30f, 1e30f},
        .front = GL_CW,
        .what = "occluder warm-up",
    };
    if ((r = rtp_rc_faces_draw(rc, &rc->occt, &f, req, g->view.eye, 1, 1, m, diag)))
        return r;
    struct geom g1 = *g;
    struct rtp_rc_out tmp;
    g1.w = g1.h = 1;
    memset(&tmp, 0, sizeof tmp);
    return reject_pass(rc, req, &g1, 0.0f, &tmp, diag);
}

/* The full-screen triangle into the layer targets, the brick, grid, lip
 * and proxy textures bound; out->ms_render gets its time plus ms_proxy. */
static int draw(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                bool proxy, double ms_proxy, struct rtp_rc_out *out, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    rtp_rc_bind_brick(rc);
    gl->ActiveTexture(GL_TEXTURE1);
    gl->BindTexture(GL_TEXTURE_3D, rc->grid_tex);
    gl->ActiveTexture(GL_TEXTURE2);
    gl->BindTexture(GL_TEXTURE_3D, rc->lip_tex);
    gl->ActiveTexture(GL_TEXTURE3);
    gl->BindTexture(GL_TEXTURE_2D, rc->px.tex);
    gl->ActiveTexture(GL_TEXTURE6);
    gl->BindTexture(GL_TEXTURE_2D, rc->occt.tex);
    gl->ActiveTexture(GL_TEXTURE0);

    GLenum bufs[MAX_LAYERS];
    for (uint32_t l = 0; l < MAX_LAYERS; l++)
        bufs[l] = l < g->nlayers ? GL_COLOR_ATTACHMENT0 + l : GL_NONE;
    bool zreject = early_z(rc, proxy);
    gl->BindFramebuffer(GL_FRAMEBUFFER, rc->fbo);
    if (zreject != rc->fbo_depth) {
        /* attached only while used: a smaller proxy target would clip */
        gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER,
                                    zreject ? rc->px.depth : 0);
        rc->fbo_depth = zreject;
    }
    gl->DrawBuffers((GLsizei)rc->fb_layers, bufs);
    gl->Viewport(0, 0, (GLsizei)g->w, (GLsizei)g->h);
    /* the targets keep the largest size seen; a clear ignores the viewport */
    gl->Scissor(0, 0, (GLsizei)g->w, (GLsizei)g->h);
    gl->Enable(GL_SCISSOR_TEST);
    gl->BindVertexArray(rc->vao);
    uint64_t t0 = rtp_now_us();
    /* "no hit" everywhere: the shader discards rays without a first hit */
    const GLuint none[4] = {0x7f800000u, 0, 0, 0}; /* +inf depth, black */
    for (uint32_t l = 0; l < g->nlayers; l++)
        gl->ClearBufferuiv(GL_COLOR, (GLint)l, none);
    if (zreject) {
        gl->Enable(GL_DEPTH_TEST);
        gl->DepthFunc(GL_GREATER);
        gl->DepthMask(GL_FALSE);
    }
    gl->DrawArrays(GL_TRIANGLES, 0, 3);
    if (zreject) {
        gl->DepthMask(GL_TRUE);
        gl->Disable(GL_DEPTH_TEST);
    }
    gl->Disable(GL_SCISSOR_TEST);
    gl->Finish();
    out->ms_render = rtp_rc_ms_since(t0) + ms_proxy;
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "frame %llu: draw failed",
                            (unsigned long long)req->frame_id);
    return 0;
}

/* The rectangle, layers, buffers and upload times of *out. */
static void fill_out(const struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                     bool proxy, struct rtp_rc_out *out)
{
    out->x = g->x;
    out->y = g->y;
    out->w = g->w;
    out->h = g->h;
    out->nlayers = g->nlayers;
    out->has_curv = req->shade == RTP_SHADE_CURV_RAW;
    out->bgr = rc->bgr;
    out->depth = rc->depth;
    out->curv = rc->curv;
    out->has_surf = false;
    out->surf = NULL;
    out->ms_upload = rc->ms_upload;
    out->ms_grid = rc->ms_grid;
    out->proxy = proxy;
    out->proxy_faces = proxy ? rc->nfaces_drawn : 0;
}

/* Several surfaces, after the read-back of nread layers: screen space
 * blends each pixel's crossings into layer 0 (depth and curvature of the
 * first one blended); object space sends the layers with a crossing and
 * their surface plane, for the compositor to merge and blend. */
static void finish_multi(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                         uint32_t nread, struct rtp_rc_out *out)
{
    size_t px = (size_t)g->w * g->h;
    if (req->decomp == RTP_DECOMP_OBJECT) {
        out->nlayers = nread ? nread : 1;
        out->has_surf = true;
        out->surf = rc->surf;
        return;
    }
    bool curv = req->shade == RTP_SHADE_CURV_RAW;
    for (size_t i = 0; i < px; i++) {
        uint8_t c[3];
        int f =
            nread ? rtp_surf_blend(req, rc->bgr + 3 * i, px * 3, rc->surf + i, px, nread, c) : -1;
        memcpy(rc->bgr + 3 * i, f >= 0 ? c : (const uint8_t[3]){0, 0, 0}, 3);
        rc->depth[i] = f >= 0 ? rc->depth[(size_t)f * px + i] : INFINITY;
        if (curv) {
            rc->curv[2 * i] = f >= 0 ? rc->curv[2 * ((size_t)f * px + i)] : 0.0f;
            rc->curv[2 * i + 1] = f >= 0 ? rc->curv[2 * ((size_t)f * px + i) + 1] : 0.0f;
        }
    }
    out->nlayers = 1;
}

/* The layers into rc's framelet buffers (depth, BGR, curvature, fetch
 * counts) and the rest of *out. */
static int read_back(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                     bool proxy, struct rtp_rc_out *out, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    uint32_t w = g->w, h = g->h;
    uint64_t t0 = rtp_now_us();
    size_t px = (size_t)w * h;
    /* RTP_STATS (measurements): the march's counters in the curvature
     * channels, read back as their bits */
    bool curv = req->shade == RTP_SHADE_CURV_RAW ||
                (rc->desc.defines && strstr(rc->desc.defines, "RTP_STATS"));
    double fetches = 0.0;
    gl->PixelStorei(GL_PACK_ALIGNMENT, 4);
    uint32_t nread = g->nlayers;
    for (uint32_t l = 0; l < g->nlayers; l++) {
        bool any = false;
        for (uint32_t y0 = 0; y0 < h; y0 += RB_ROWS) {
            /* in bands of rows: the RGBA32UI staging buffer stays small */
            uint32_t nr = h - y0 < RB_ROWS ? h - y0 : RB_ROWS;
            size_t p0 = (size_t)y0 * w, pn = p0 + (size_t)nr * w;
            const uint32_t *p = rc->rbuf;
            uint8_t *bgr = rc->bgr + l * px * 3;
            float *dep = rc->depth + l * px;
            float *cv = rc->curv + l * px * 2;
            uint8_t *sf = rc->surf + l * px;
            gl->ReadBuffer(GL_COLOR_ATTACHMENT0 + l);
            gl->ReadPixels(0, (GLint)y0, (GLsizei)w, (GLsizei)nr, GL_RGBA_INTEGER, GL_UNSIGNED_INT,
                           rc->rbuf);
            for (size_t i = p0; i < pn; i++, p += 4) {
                uint32_t c = p[3];
                memcpy(&dep[i], &p[0], 4);
                bgr[3 * i] = (uint8_t)(c & 0xff);
                bgr[3 * i + 1] = (uint8_t)(c >> 8 & 0xff);
                bgr[3 * i + 2] = (uint8_t)(c >> 16 & 0xff);
                if (curv) {
                    memcpy(&cv[2 * i], &p[1], 4);
                    memcpy(&cv[2 * i + 1], &p[2], 4);
                }
                if (rc->desc.count_fetches && l == 0)
                    fetches += p[2];
                if (g->multi) {
                    bool hit = p[0] != 0x7f800000u;
                    sf[i] = hit ? (uint8_t)(c >> 24) : RTP_SURF_NONE;
                    any = any || hit;
                }
            }
        }
        /* a pixel's crossings fill its layers from the first: a layer
         * without any ends them (and what is read back) */
        if (g->multi && !any) {
            nread = l;
            break;
        }
    }
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "frame %llu: readback failed",
                            (unsigned long long)req->frame_id);
    fill_out(rc, req, g, proxy, out);
    if (g->multi)
        finish_multi(rc, req, g, nread, out);
    out->ms_readback = rtp_rc_ms_since(t0);
    out->fetches_per_pixel = rc->desc.count_fetches ? fetches / (double)px : 0;
    return 0;
}

/* Whether the ray through pixel (i, j) of the image enters the owned box in
 * front of the eye: the shader's ray and slab test in float, so a pixel on
 * the silhouette counts as it is drawn, up to rounding (the direction is
 * not normalized: scaling it moves no sign of t_out - max(t_in, 0)). */
struct march_cam {
    float e[3], f[3], ra[3], ua[3], lo[3], hi[3], iw, ih;
};

static bool marches(const struct march_cam *c, uint32_t i, uint32_t j)
{
    float nx = 2.0f * ((float)i + 0.5f) * c->iw - 1.0f;
    float ny = 1.0f - 2.0f * ((float)j + 0.5f) * c->ih;
    float tin = 0.0f, tout = INFINITY;
    for (int k = 0; k < 3; k++) {
        float d = c->f[k] + nx * c->ra[k] + ny * c->ua[k];
        float inv = 1.0f / (fabsf(d) < 1e-30f ? 1e-30f : d);
        float ta = (c->lo[k] - c->e[k]) * inv, tb = (c->hi[k] - c->e[k]) * inv;
        float mn = ta < tb ? ta : tb, mx = ta < tb ? tb : ta; /* not fminf: a libm call */
        tin = mn > tin ? mn : tin;
        tout = mx < tout ? mx : tout;
    }
    return tout > tin;
}

/* v (a whole number, or infinite, or NaN) as a pixel index in [lo, hi]. */
static uint32_t px_clamp(double v, uint32_t lo, uint32_t hi)
{
    return !(v > lo) ? lo : v >= hi ? hi : (uint32_t)v;
}

/* The pixels of the tile whose rays enter the owned box (FRAMELET pixels:
 * the rays the shader marches). Only the rectangle the box's corners
 * project to (plus a pixel) is searched, each row from both ends inward,
 * since a row's rays span a plane through the eye that meets the convex box
 * in one interval; with a corner behind the eye, every pixel is tested. The
 * search took 0.3 ms at 512x512 for a box over a third of the image on
 * the 2-core test machine, the plain per-pixel test 3 ms. */
static uint32_t count_marched(const struct rtp_frame_req *req, const struct geom *g)
{
    const struct rtp_rc_view *v = &g->view;
    struct march_cam c = {.iw = 1.0f / (float)req->width, .ih = 1.0f / (float)req->height};
    double ra2 = 0, ua2 = 0;
    for (int k = 0; k < 3; k++) {
        c.e[k] = (float)v->eye[k];
        c.f[k] = (float)v->f[k];
        c.ra[k] = (float)v->ra[k];
        c.ua[k] = (float)v->ua[k];
        c.lo[k] = g->blo[k];
        c.hi[k] = g->bhi[k];
        ra2 += v->ra[k] * v->ra[k];
        ua2 += v->ua[k] * v->ua[k];
    }
    double x0 = g->x, x1 = g->x + g->w, y0 = g->y, y1 = g->y + g->h; /* pixels [x0, x1) */
    double px_lo = INFINITY, px_hi = -INFINITY, py_lo = INFINITY, py_hi = -INFINITY;
    bool behind = false;
    for (int n = 0; n < 8 && !behind; n++) {
        double q[3], z = 0, qx = 0, qy = 0;
        for (int k = 0; k < 3; k++) {
            q[k] = (n >> k & 1 ? g->bhi[k] : g->blo[k]) - v->eye[k];
            z += q[k] * v->f[k];
            qx += q[k] * v->ra[k];
            qy += q[k] * v->ua[k];
        }
        behind = z <= 1e-6 * sqrt(g->diag2);
        double nx = qx / (z * ra2), ny = qy / (z * ua2); /* the corner's ndc */
        double px = (nx + 1) * 0.5 * req->width - 0.5, py = (1 - ny) * 0.5 * req->height - 0.5;
        px_lo = fmin(px_lo, px), px_hi = fmax(px_hi, px);
        py_lo = fmin(py_lo, py), py_hi = fmax(py_hi, py);
    }
    if (!behind) {
        x0 = fmax(x0, floor(px_lo) - 1), x1 = fmin(x1, ceil(px_hi) + 2);
        y0 = fmax(y0, floor(py_lo) - 1), y1 = fmin(y1, ceil(py_hi) + 2);
    }
    uint32_t n = 0;
    /* whole pixels inside the rectangle (a corner's projection may be
     * infinite, which leaves an empty range) */
    uint32_t i0 = px_clamp(x0, g->x, g->x + g->w), i1 = px_clamp(x1, g->x, g->x + g->w);
    uint32_t j0 = px_clamp(y0, g->y, g->y + g->h), j1 = px_clamp(y1, g->y, g->y + g->h);
    for (uint32_t j = j0; j < j1; j++) {
        uint32_t i = i0, k = i1;
        if (behind) {
            for (; i < k; i++)
                n += marches(&c, i, j);
            continue;
        }
        while (i < k && !marches(&c, i, j))
            i++;
        while (k > i && !marches(&c, k - 1, j))
            k--;
        n += k - i;
    }
    return n;
}

/* The rays the occluder pass culled whole: the shader's test per pixel
 * (tlim < tb_in, tlim = t_occ + margin + 3 dt) recomputed here in float
 * over the read-back target, for rays that enter the owned box; up to
 * rounding, for tests and RTP_RC_VERBOSE. */
static int count_culled(struct rtp_rc *rc, const struct rtp_frame_req *req, const struct geom *g,
                        float margin, struct rtp_rc_out *out, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    size_t px = (size_t)g->w * g->h;
    if (rtp_grow((void **)&rc->occ_rb, &rc->occ_rb_cap, px * sizeof(float)))
        return rtp_diag_set(diag, RTP_ENOMEM, "culled rays: out of memory");
    gl->BindFramebuffer(GL_FRAMEBUFFER, rc->occt.fbo);
    gl->ReadBuffer(GL_COLOR_ATTACHMENT0);
    gl->PixelStorei(GL_PACK_ALIGNMENT, 4);
    gl->ReadPixels(0, 0, (GLsizei)g->w, (GLsizei)g->h, GL_RED, GL_FLOAT, rc->occ_rb);
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "culled rays: read-back failed");
    const struct rtp_rc_view *v = &g->view;
    uint32_t n = 0;
    for (uint32_t j = 0; j < g->h; j++)
        for (uint32_t i = 0; i < g->w; i++) {
            /* target row j is the image's row y + j (the shader's pix) */
            float tocc = rc->occ_rb[(size_t)j * g->w + i];
            double nx = 2.0 * (g->x + i + 0.5) / req->width - 1.0;
            double ny = 1.0 - 2.0 * (g->y + j + 0.5) / req->height;
            double d[3], l = 0, tin = 0, tout = INFINITY, lv = 0;
            for (int k = 0; k < 3; k++) {
                d[k] = v->f[k] + nx * v->ra[k] + ny * v->ua[k];
                l += d[k] * d[k];
            }
            l = sqrt(l);
            for (int k = 0; k < 3; k++) {
                d[k] /= l;
                lv += (d[k] * g->isp[k]) * (d[k] * g->isp[k]);
                double inv = 1.0 / (fabs(d[k]) < 1e-30 ? 1e-30 : d[k]);
                double ta = (g->blo[k] - v->eye[k]) * inv, tb = (g->bhi[k] - v->eye[k]) * inv;
                tin = fmax(tin, fmin(ta, tb));
                tout = fmin(tout, fmax(ta, tb));
            }
            double dt = req->step / sqrt(lv);
            if (tout > tin && (double)tocc + margin + 3.0 * dt < tin)
                n++;
        }
    out->occ_culled = n;
    return 0;
}

void rtp_rc_framelet(const struct rtp_rc_out *out, const struct rtp_frame_req *req, uint32_t rank,
                     struct rtp_framelet *fl)
{
    assert(out && req && fl);
    *fl = (struct rtp_framelet){
        .frame_id = req->frame_id,
        .rank = rank,
        .decomp = req->decomp,
        .nlayers = (uint8_t)out->nlayers,
        .has_curv = out->has_curv,
        .width = req->width,
        .height = req->height,
        .x = out->x,
        .y = out->y,
        .w = out->w,
        .h = out->h,
        .render_ms = (float)(out->ms_render + out->ms_readback + out->ms_skip),
        .pixels = out->pixels,
        .bgr = out->bgr,
        .depth = (const uint8_t *)out->depth,
        .curv = out->has_curv ? (const uint8_t *)out->curv : NULL,
        .has_surf = out->has_surf,
        .surf = out->has_surf ? out->surf : NULL,
    };
}

int rtp_rc_render(struct rtp_rc *rc, const struct rtp_frame_req *req,
                  const struct rtp_assign *assign, struct rtp_rc_out *out, struct rtp_diag *diag)
{
    struct geom g;
    bool skip, proxy, occ;
    float occ_margin;
    double ms_proxy = 0.0;
    const struct prog *pg;
    int r;

    assert(rc && req && out);
    memset(out, 0, sizeof *out);
    memset(&g, 0, sizeof g);
    if (!rc->have_brick)
        return rtp_diag_set(diag, RTP_EINVAL, "render: no brick uploaded");
    if (rtp_ctx_make_current(rc->ctx))
        return rtp_diag_set(diag, RTP_EGL, "render: cannot make the context current");
    rc->req_msg.type = RTP_MSG_FRAME_REQ;
    rc->req_msg.u.frame_req = *req;
    if ((r = rtp_msg_validate(&rc->req_msg, diag)))
        return r;
    if ((r = frame_geometry(rc, req, assign, &g, diag)))
        return r;
    skip = !(req->flags & RTP_FRAME_NO_SKIP);
    const float iso1[RTP_SURF_MAX] = {(float)g.iso_tex};
    if (skip && !g.empty &&
        (r = rtp_rc_grid_upload(rc, g.multi ? g.isos_tex : iso1, g.multi ? g.nsurf : 1,
                                &out->ms_skip, diag)))
        return r;
    if (g.footprint && skip && !g.empty && active_footprint(rc, req, &g))
        g.empty = true;
    if (g.empty) {
        /* a 0x0 framelet at once: no ray meets the box or none can hit in it */
        g.x = g.y = g.w = g.h = 0;
        fill_out(rc, req, &g, false, out);
        return 0;
    }
    /* Targets for the whole image: a tile or footprint never exceeds it,
     * and one that grows past what it had before reallocates them */
    if ((r = ensure_targets(rc, req->width, req->height, g.nlayers, diag)) ||
        (skip && (r = warm_culling(rc, req, &g, diag))) ||
        (r = skip_pass(rc, req, &g, skip, &proxy, &ms_proxy, diag)) ||
        (r = occ_pass(rc, req, &g, &occ, &occ_margin, out, diag)))
        return r;
    unsigned var = variant_of(rc, req, &g, skip, proxy, occ);
    /* A brick that may be culled builds its twin of the other culling
     * choice with it: whether the occluder pass finds faces in front of the
     * brick changes as bricks and view move, and a first build mid-orbit
     * stalls the rank (the head's balanced slabs, 4 ranks at 512^2: 450-500
     * ms of every rank's CPU at frame 3, 320 ms of one at frame 13). */
    if ((cullable(rc, &g) && !rtp_rc_prog_get(rc, var ^ V_OCC, diag)) ||
        !(pg = rtp_rc_prog_get(rc, var, diag)))
        return RTP_EGL;
    if (occ && early_z(rc, proxy) && (r = reject_pass(rc, req, &g, occ_margin, out, diag)))
        return r;
    set_uniforms(rc, pg, req, &g);
    rc->gl.Uniform1f(pg->u.u_occ_margin, occ_margin);
    double ms_occ = out->ms_occ;
    size_t occ_faces = out->occ_faces;
    if ((r = draw(rc, req, &g, proxy, ms_proxy + ms_occ, out, diag)) ||
        (r = read_back(rc, req, &g, proxy, out, diag)))
        return r;
    out->occ = occ;
    out->ms_occ = ms_occ;
    out->ms_proxy = ms_proxy;
    out->occ_faces = occ_faces;
    if (occ && rc->occ_count && (r = count_culled(rc, req, &g, occ_margin, out, diag)))
        return r;
    out->pixels = count_marched(req, &g);
    return 0;
}

int rtp_rc_probe(struct rtp_rc *rc, const float *pts, uint32_t n, bool trilinear, float *out,
                 struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    struct prog pg = {0};
    GLuint tex = 0, prog;
    float *p4 = NULL;
    uint32_t *rb = NULL;
    int r = 0;

    assert(rc && pts && out);
    if (!rc->have_brick || n == 0 || n > RTP_IMAGE_DIM_MAX)
        return rtp_diag_set(diag, RTP_EINVAL, "probe: no brick or n = %u", n);
    if (rtp_ctx_make_current(rc->ctx))
        return rtp_diag_set(diag, RTP_EGL, "probe: cannot make the context current");
    if (rtp_rc_prog_build(rc, "fullscreen.vert", "probe.frag", V_CUBIC, &pg, diag))
        return RTP_EGL;
    prog = pg.id;
    p4 = calloc((size_t)n * 4, sizeof *p4);
    rb = calloc((size_t)n * 4, sizeof *rb);
    if (!p4 || !rb) {
        r = rtp_diag_set(diag, RTP_ENOMEM, "probe: out of memory");
        goto out;
    }
    for (uint32_t i = 0; i < n; i++)
        memcpy(p4 + 4 * i, pts + 3 * i, 3 * sizeof *p4);
    if ((r = ensure_targets(rc, n, 1, 3, diag)))
        goto out;
    gl->GenTextures(1, &tex);
    gl->ActiveTexture(GL_TEXTURE3);
    gl->BindTexture(GL_TEXTURE_2D, tex);
    gl->TexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, (GLsizei)n, 1, 0, GL_RGBA, GL_FLOAT, p4);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    rtp_rc_bind_brick(rc);
    gl->UseProgram(prog);
    gl->Uniform1i(gl->GetUniformLocation(prog, "u_vol"), 0);
    gl->Uniform1i(gl->GetUniformLocation(prog, "u_voln"), 5);
    gl->Uniform1i(gl->GetUniformLocation(prog, "u_pts"), 3);
    gl->Uniform1i(gl->GetUniformLocation(prog, "u_trilinear"), trilinear);
    gl->Uniform3f(gl->GetUniformLocation(prog, "u_dlo"), (float)rc->dlo[0], (float)rc->dlo[1],
                  (float)rc->dlo[2]);
    gl->Uniform3f(gl->GetUniformLocation(prog, "u_inv_dsize"), 1.0f / (float)rc->dsize[0],
                  1.0f / (float)rc->dsize[1], 1.0f / (float)rc->dsize[2]);
    GLenum bufs[MAX_LAYERS];
    for (uint32_t l = 0; l < MAX_LAYERS; l++)
        bufs[l] = l < 3 ? GL_COLOR_ATTACHMENT0 + l : GL_NONE;
    gl->BindFramebuffer(GL_FRAMEBUFFER, rc->fbo);
    gl->DrawBuffers((GLsizei)rc->fb_layers, bufs);
    gl->Viewport(0, 0, (GLsizei)n, 1);
    gl->BindVertexArray(rc->vao);
    gl->DrawArrays(GL_TRIANGLES, 0, 3);
    for (uint32_t l = 0; l < 3; l++) {
        gl->ReadBuffer(GL_COLOR_ATTACHMENT0 + l);
        gl->ReadPixels(0, 0, (GLsizei)n, 1, GL_RGBA_INTEGER, GL_UNSIGNED_INT, rb);
        for (uint32_t i = 0; i < n; i++)
            for (uint32_t c = 0; c < 4; c++)
                if (4 * l + c < 10)
                    memcpy(&out[10 * i + 4 * l + c], &rb[4 * i + c], 4);
    }
    if (gl->GetError() != GL_NO_ERROR)
        r = rtp_diag_set(diag, RTP_EGL, "probe: GL error");
out:
    if (tex)
        gl->DeleteTextures(1, &tex);
    gl->DeleteProgram(prog);
    free(p4);
    free(rb);
    return r;
}
