/* raycaster/proxy: the proxy geometry: the exposed faces of the skip grid's
 * non-below blocks per isovalue, uploaded with the classified grid, and the
 * pass that rasterizes them so the march starts at the first such face. */
#include <assert.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/render_int.h"

/* proxy faces are widened by this many voxels (ray rounding) */
#define PROXY_EPS 0.1f
/* winding of the faces seen from outside, after the y-mirroring projection */
#ifndef PROXY_FRONT
#define PROXY_FRONT GL_CW
#endif

static bool below(uint8_t cell)
{
    return (cell & 3u) == RTP_SKIP_BELOW;
}

/* Exposed faces of non-below blocks (towards a below block or the grid's
 * outside), in block order and faces -x +x -y +y -z +z within a block; one
 * pass into a doubling buffer, padded to whole rows of the quad texture. */
static int build_quads(struct rtp_rc *rc)
{
    const struct rtp_skip *sk = &rc->skip;
    size_t gx = sk->dims[0], gy = sk->dims[1], gz = sk->dims[2], sz = gx * gy;
    size_t n = 0, cap = rc->quads_cap / sizeof(uint32_t);
    const uint8_t *c = sk->cells;
    if (rtp_grow((void **)&rc->qrow, &rc->qrow_cap, (gy * gz + 1) * sizeof(uint32_t)))
        return RTP_ENOMEM;
    for (size_t z = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++) {
            rc->qrow[z * gy + y] = (uint32_t)n;
            for (size_t x = 0, i = (z * gy + y) * gx; x < gx; x++, i++) {
                if (below(c[i]))
                    continue;
                if (n + 6 > cap) {
                    size_t nc = 2 * cap > n + 6 + RTP_RC_QUAD_W ? 2 * cap : n + 6 + RTP_RC_QUAD_W;
                    nc = nc / RTP_RC_QUAD_W * RTP_RC_QUAD_W;
                    if (rtp_grow((void **)&rc->quads, &rc->quads_cap, nc * sizeof(uint32_t)))
                        return RTP_ENOMEM;
                    cap = nc;
                }
                /* a neighbour's index only where it exists */
                const bool exposed[6] = {
                    x == 0 || below(c[i - 1]),  x + 1 == gx || below(c[i + 1]),
                    y == 0 || below(c[i - gx]), y + 1 == gy || below(c[i + gx]),
                    z == 0 || below(c[i - sz]), z + 1 == gz || below(c[i + sz]),
                };
                for (uint32_t f = 0; f < 6; f++)
                    if (exposed[f])
                        rc->quads[n++] = (uint32_t)i << 3 | f;
            }
        }
    rc->qrow[gy * gz] = (uint32_t)n;
    rc->nquads = n;
    return 0;
}

void rtp_rc_quads_upload(struct rtp_rc *rc, GLuint tex, const uint32_t *runs, size_t n)
{
    struct rtp_gl *gl = &rc->gl;
    gl->ActiveTexture(GL_TEXTURE4);
    gl->BindTexture(GL_TEXTURE_2D, tex);
    if (n) {
        gl->PixelStorei(GL_UNPACK_ALIGNMENT, 4);
        gl->TexImage2D(GL_TEXTURE_2D, 0, GL_RG32UI, (GLsizei)RTP_RC_QUAD_W,
                       (GLsizei)((n + RTP_RC_QUAD_W - 1) / RTP_RC_QUAD_W), 0, GL_RG_INTEGER,
                       GL_UNSIGNED_INT, runs);
        gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    }
    gl->ActiveTexture(GL_TEXTURE0);
}

size_t rtp_rc_runs_bytes(size_t n)
{
    return (n + RTP_RC_QUAD_W - 1) / RTP_RC_QUAD_W * RTP_RC_QUAD_W * 2 * sizeof(uint32_t);
}

int rtp_rc_runs_begin(struct rtp_rc *rc, struct rtp_rc_runs *m, uint32_t **buf, size_t *cap,
                      const uint32_t dims[3])
{
    size_t gx = dims[0];
    if (rtp_grow((void **)&rc->run_col, &rc->run_col_cap, 2 * gx * sizeof(size_t)))
        return RTP_ENOMEM;
    memset(m, 0, sizeof *m);
    m->buf = buf;
    m->cap = cap;
    m->gx = gx;
    m->sz = gx * dims[1];
    m->col = rc->run_col;
    memset(m->col, 0, 2 * gx * sizeof(size_t));
    return 0;
}

int rtp_rc_runs_add(struct rtp_rc_runs *m, size_t i, size_t x, size_t y, size_t z, uint32_t f)
{
    assert(x < m->gx);
    if (f >= 6)
        return RTP_EINVAL;
    size_t *slot = f >= 2 ? &m->last[f] : &m->col[f * m->gx + x];
    if (*slot) {
        uint32_t *e = *m->buf + 2 * (*slot - 1);
        size_t b = e[0] >> 3, len = e[1];
        /* a y or z face: the run's last block is the one before i in its
         * row; an x face: the run's last row is y - 1 in this slice */
        bool next =
            f >= 2 ? x > 0 && b + len == i : b / m->sz == z && (b % m->sz) / m->gx + len == y;
        if (next) {
            e[1]++;
            return 0;
        }
    }
    if (rtp_rc_runs_bytes(m->n + 1) > *m->cap) {
        size_t nc = rtp_rc_runs_bytes(2 * m->n + 1);
        if (rtp_grow((void **)m->buf, m->cap, nc))
            return RTP_ENOMEM;
    }
    uint32_t *e = *m->buf + 2 * m->n;
    e[0] = (uint32_t)i << 3 | f;
    e[1] = 1;
    *slot = ++m->n;
    return 0;
}

/* The faces one at a time, as runs of 1, into tex (rc->cull as scratch) */
static int upload_singles(struct rtp_rc *rc, GLuint tex, const uint32_t *codes, size_t n)
{
    if (rtp_grow((void **)&rc->cull, &rc->cull_cap, rtp_rc_runs_bytes(n ? n : 1)))
        return RTP_ENOMEM;
    for (size_t q = 0; q < n; q++) {
        rc->cull[2 * q] = codes[q];
        rc->cull[2 * q + 1] = 1;
    }
    rtp_rc_quads_upload(rc, tex, rc->cull, n);
    return 0;
}

int rtp_rc_grid_upload(struct rtp_rc *rc, const float *iso_tex, uint32_t niso, double *ms,
                       struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    uint64_t t0 = rtp_now_us();
    bool same = rc->skip.iso_valid && rc->grid_uploaded && rc->skip.niso == niso;
    for (uint32_t i = 0; same && i < niso; i++)
        same = rc->skip.isos[i] == iso_tex[i];
    if (same) {
        *ms = 0.0;
        return 0;
    }
    if (rtp_skip_classify_n(&rc->skip, iso_tex, niso) || build_quads(rc) ||
        upload_singles(rc, rc->quad_tex, rc->quads, rc->nquads))
        return rtp_diag_set(diag, RTP_ENOMEM, "skip grid classification: out of memory");
    gl->ActiveTexture(GL_TEXTURE1);
    gl->BindTexture(GL_TEXTURE_3D, rc->grid_tex);
    gl->PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    gl->TexImage3D(GL_TEXTURE_3D, 0, GL_R8UI, (GLsizei)rc->skip.dims[0], (GLsizei)rc->skip.dims[1],
                   (GLsizei)rc->skip.dims[2], 0, GL_RED_INTEGER, GL_UNSIGNED_BYTE, rc->skip.cells);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_BASE_LEVEL, 0);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAX_LEVEL, 0);
    gl->ActiveTexture(GL_TEXTURE0);
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "skip grid upload failed");
    rc->grid_uploaded = true;
    *ms = rtp_rc_ms_since(t0);
    return 0;
}

int rtp_rc_dtarget_grow(struct rtp_rc *rc, struct rtp_rc_dtarget *t, unsigned unit, uint32_t w,
                        uint32_t h, const char *what, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    if (!t->fbo) {
        gl->GenTextures(1, &t->tex);
        gl->GenRenderbuffers(1, &t->depth);
        gl->GenFramebuffers(1, &t->fbo);
    }
    if (w <= t->w && h <= t->h)
        return 0;
    uint32_t nw = w > t->w ? w : t->w, nh = h > t->h ? h : t->h;
    gl->ActiveTexture(GL_TEXTURE0 + unit);
    gl->BindTexture(GL_TEXTURE_2D, t->tex);
    gl->TexImage2D(GL_TEXTURE_2D, 0, GL_R32F, (GLsizei)nw, (GLsizei)nh, 0, GL_RED, GL_FLOAT, NULL);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindRenderbuffer(GL_RENDERBUFFER, t->depth);
    gl->RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, (GLsizei)nw, (GLsizei)nh);
    gl->BindFramebuffer(GL_FRAMEBUFFER, t->fbo);
    gl->FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, t->tex, 0);
    gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, t->depth);
    t->w = nw;
    t->h = nh;
    if (gl->CheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
        return rtp_diag_set(diag, RTP_EGL, "%s target %ux%u incomplete", what, nw, nh);
    return 0;
}

void rtp_rc_dtarget_free(struct rtp_rc *rc, struct rtp_rc_dtarget *t)
{
    struct rtp_gl *gl = &rc->gl;
    gl->DeleteTextures(1, &t->tex);
    gl->DeleteRenderbuffers(1, &t->depth);
    gl->DeleteFramebuffers(1, &t->fbo);
    memset(t, 0, sizeof *t);
}

/* The element buffer of n faces or more bound to rc->vao: face q's
 * corners 4q .. 4q+3 as the triangles 0 1 2 and 0 2 3, so llvmpipe's
 * vertex cache shades each corner once (6 vertices a face without it). */
static int face_indices(struct rtp_rc *rc, size_t n, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    if (!rc->face_ibo)
        gl->GenBuffers(1, &rc->face_ibo);
    gl->BindBuffer(GL_ELEMENT_ARRAY_BUFFER, rc->face_ibo);
    if (n <= rc->face_ibo_n)
        return 0;
    size_t nn = n > 2 * rc->face_ibo_n ? n : 2 * rc->face_ibo_n;
    if (nn > (size_t)INT32_MAX / 6)
        return rtp_diag_set(diag, RTP_ERANGE, "%zu faces: too many to index", nn);
    uint32_t *ix = malloc(nn * 6 * sizeof *ix);
    if (!ix)
        return rtp_diag_set(diag, RTP_ENOMEM, "face indices: out of memory for %zu faces", nn);
    static const uint32_t tri[6] = {0, 1, 2, 0, 2, 3};
    for (size_t q = 0; q < nn; q++)
        for (int k = 0; k < 6; k++)
            ix[6 * q + k] = (uint32_t)(4 * q) + tri[k];
    gl->BufferData(GL_ELEMENT_ARRAY_BUFFER, (GLsizeiptr)(nn * 6 * sizeof *ix), ix, GL_STATIC_DRAW);
    free(ix);
    rc->face_ibo_n = nn;
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "face indices: %zu faces do not fit", nn);
    return 0;
}

int rtp_rc_faces_draw(struct rtp_rc *rc, struct rtp_rc_dtarget *t, const struct rtp_rc_faces *f,
                      const struct rtp_frame_req *req, const double eye[3], uint32_t w, uint32_t h,
                      const GLfloat m[16], struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    const struct prog *pg = f->prog;
    const GLfloat far_t[4] = {FLT_MAX, 0, 0, 0}, one = 1.0f;
    const GLenum buf0 = GL_COLOR_ATTACHMENT0;
    int r;
    gl->BindVertexArray(rc->vao);
    if (f->nfaces && (r = face_indices(rc, f->nfaces, diag)))
        return r;
    gl->BindFramebuffer(GL_FRAMEBUFFER, t->fbo);
    gl->DrawBuffers(1, &buf0);
    gl->Viewport(0, 0, (GLsizei)w, (GLsizei)h);
    /* the target keeps the largest size seen; a clear ignores the viewport */
    gl->Scissor(0, 0, (GLsizei)w, (GLsizei)h);
    gl->Enable(GL_SCISSOR_TEST);
    gl->ClearBufferfv(GL_COLOR, 0, far_t);
    gl->ClearBufferfv(GL_DEPTH, 0, &one);
    gl->UseProgram(pg->id);
    gl->UniformMatrix4fv(pg->u.u_proj, 1, GL_FALSE, m);
    gl->Uniform1i(pg->u.u_quads, 4);
    gl->Uniform3i(pg->u.u_gdim, (GLint)f->gdim[0], (GLint)f->gdim[1], (GLint)f->gdim[2]);
    gl->Uniform1f(pg->u.u_block, f->block);
    gl->Uniform1f(pg->u.u_eps, f->eps);
    gl->Uniform3f(pg->u.u_vrlo, f->vrlo[0], f->vrlo[1], f->vrlo[2]);
    gl->Uniform3f(pg->u.u_vrhi, f->vrhi[0], f->vrhi[1], f->vrhi[2]);
    gl->Uniform3f(pg->u.u_dlo, f->dlo[0], f->dlo[1], f->dlo[2]);
    gl->Uniform3f(pg->u.u_sp, rc->spacing[0], rc->spacing[1], rc->spacing[2]);
    gl->Uniform3f(pg->u.u_peye, (float)eye[0], (float)eye[1], (float)eye[2]);
    gl->ActiveTexture(GL_TEXTURE4);
    gl->BindTexture(GL_TEXTURE_2D, f->quads);
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindVertexArray(rc->vao);
    gl->Enable(GL_DEPTH_TEST);
    gl->DepthFunc(GL_LESS);
    /* a ray enters a union of blocks through a face looking at it: back
     * faces cannot be its first entry */
    gl->Enable(GL_CULL_FACE);
    gl->CullFace(GL_BACK);
    gl->FrontFace(f->front);
    if (f->nfaces)
        gl->DrawElements(GL_TRIANGLES, (GLsizei)(6 * f->nfaces), GL_UNSIGNED_INT, NULL);
    gl->Disable(GL_CULL_FACE);
    gl->Disable(GL_DEPTH_TEST);
    gl->Disable(GL_SCISSOR_TEST);
    if (gl->GetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "frame %llu: %s pass failed",
                            (unsigned long long)req->frame_id, f->what);
    return 0;
}

/* The world -> clip matrix of the tile x, y, w, h (column-major) for the
 * squared distances d2 (eye to the grid's box), far2 (eye to its farthest
 * corner) and the squared image-plane axes ra2, ua2. */
void rtp_rc_projection(const struct rtp_rc_view *v, const struct rtp_frame_req *req, uint32_t x,
                       uint32_t y, uint32_t w, uint32_t h, double d2, double far2, double ra2,
                       double ua2, GLfloat m[16], double row[4][4])
{
    const double *eye = v->eye, *f = v->f, *ra = v->ra, *ua = v->ua;
    /* world -> clip: X = (p-e).ra/|ra|^2, Y = (p-e).ua/|ua|^2 and z =
     * (p-e).f give the pixel's ndc (X/z, Y/z) of docs/CONVENTIONS.md; the
     * viewport is the tile; near: every face point on a pixel ray is at
     * least the distance to the box away, so z >= that times cos */
    double nearz = 0.5 * sqrt(d2) / sqrt(1.0 + ra2 + ua2);
    double farz = 1.01 * sqrt(far2) + 1.0;
    double kx = (double)req->width / w, ky = (double)req->height / h;
    double cx = kx - 2.0 * x / w - 1.0, cy = ky - 2.0 * y / h - 1.0;
    double A = (farz + nearz) / (farz - nearz), B = -2.0 * farz * nearz / (farz - nearz);
    for (int a = 0; a < 3; a++) {
        row[0][a] = kx * ra[a] / ra2 + cx * f[a];
        row[1][a] = -ky * ua[a] / ua2 + cy * f[a];
        row[2][a] = A * f[a];
        row[3][a] = f[a];
    }
    for (int r = 0; r < 4; r++)
        row[r][3] = -(row[r][0] * eye[0] + row[r][1] * eye[1] + row[r][2] * eye[2]);
    row[2][3] += B;
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++)
            m[4 * c + r] = (GLfloat)row[r][c];
}

/* The tile's four side planes in world space, each as (n, d) with n.p + d
 * >= 0 inside: clip x and y within (1 + 4 pixels) w, from the clip rows
 * of rtp_rc_projection. Only points in front of the eye satisfy all four. */
static void tile_planes(const double row[4][4], uint32_t w, uint32_t h, double pl[4][4])
{
    double kx = 1.0 + 4.0 / w, ky = 1.0 + 4.0 / h;
    for (int c = 0; c < 4; c++) {
        pl[0][c] = row[0][c] + kx * row[3][c];
        pl[1][c] = kx * row[3][c] - row[0][c];
        pl[2][c] = row[1][c] + ky * row[3][c];
        pl[3][c] = ky * row[3][c] - row[1][c];
    }
}

/* Whether the world box lo..hi may cover a pixel of the tile: no side
 * plane has the whole box outside (the corner farthest inside along each
 * plane's normal). Conservative: a box near a corner of the frustum may
 * pass and cover nothing, never the other way round. */
static bool box_seen(double pl[4][4], const double lo[3], const double hi[3])
{
    for (int k = 0; k < 4; k++) {
        const double *n = pl[k];
        double v = n[3];
        for (int a = 0; a < 3; a++)
            v += n[a] * (n[a] > 0 ? hi[a] : lo[a]);
        if (v < 0)
            return false;
    }
    return true;
}

/* The world box of grid blocks b0 .. b1 (block coordinates, b1 past the
 * last; equal on an axis for a flat face), widened by twice the faces'
 * widening as the tile tests take it. */
static void grid_box(const struct rtp_rc *rc, const double b0[3], const double b1[3], double lo[3],
                     double hi[3])
{
    double B = rc->skip.block;
    for (int a = 0; a < 3; a++) {
        double s = rc->spacing[a];
        lo[a] = (rc->dlo[a] + b0[a] * B - 2.0 * PROXY_EPS) * s;
        hi[a] = (rc->dlo[a] + b1[a] * B + 2.0 * PROXY_EPS) * s;
    }
}

/* The faces the pass must draw, as runs into rc->cull_tex; returns the runs.
 * Only faces looking at the eye: the eye on a face's outer side of its
 * (widened) plane, with a thousandth of a voxel to spare; the rasterizer
 * would cull the others after their vertex stage (llvmpipe: ~0.1 us a face,
 * every frame). A tile (tile true) also draws only the faces it may see:
 * rows of blocks (y, z) whose box it cannot see are passed over whole
 * (~3.7k rows for the head's 86x86x43 grid), then each face of a row it
 * may see is tested alone. */
static size_t pick_faces(struct rtp_rc *rc, const double eye[3], const double row[4][4], bool tile,
                         uint32_t w, uint32_t h, struct rtp_diag *diag)
{
    double pl[4][4];
    tile_planes(row, w, h, pl);
    const struct rtp_skip *sk = &rc->skip;
    size_t gx = sk->dims[0], gy = sk->dims[1], gz = sk->dims[2];
    double B = sk->block;
    struct rtp_rc_runs runs;
    /* sized for every face as a run of its own: adding never fails */
    if (rtp_grow((void **)&rc->cull, &rc->cull_cap,
                 rtp_rc_runs_bytes(rc->nquads ? rc->nquads : 1)) ||
        rtp_rc_runs_begin(rc, &runs, &rc->cull, &rc->cull_cap, sk->dims)) {
        rtp_diag_set(diag, RTP_ENOMEM, "proxy faces of the tile: out of memory");
        return SIZE_MAX;
    }
    /* the eye in grid voxels: face planes lie at c B -+ PROXY_EPS */
    double ev[3];
    for (int a = 0; a < 3; a++)
        ev[a] = eye[a] / rc->spacing[a] - rc->dlo[a];
    const double tol = 1e-3;
    for (size_t z = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++) {
            uint32_t f0 = rc->qrow[z * gy + y], f1 = rc->qrow[z * gy + y + 1];
            if (f0 == f1)
                continue;
            size_t base = (z * gy + y) * gx;
            if (tile) {
                /* faces are in block order: the row's first and last blocks */
                double bx0 = (double)((rc->quads[f0] >> 3) - base);
                double bx1 = (double)((rc->quads[f1 - 1] >> 3) - base);
                double b0[3] = {bx0, (double)y, (double)z}, b1[3] = {bx1 + 1, y + 1.0, z + 1.0};
                double lo[3], hi[3];
                grid_box(rc, b0, b1, lo, hi);
                if (!box_seen(pl, lo, hi))
                    continue;
            }
            /* the row's y and z faces share their planes */
            const double c[3] = {0.0, (double)y, (double)z};
            for (uint32_t i = f0; i < f1; i++) {
                uint32_t code = rc->quads[i], face = code & 7u;
                int a = (int)(face >> 1);
                double bx = (double)((code >> 3) - base);
                double cb = a == 0 ? bx : c[a];
                bool front = face & 1u ? ev[a] > (cb + 1.0) * B + PROXY_EPS - tol
                                       : ev[a] < cb * B - PROXY_EPS + tol;
                if (!front)
                    continue;
                if (tile) {
                    /* the face's own box: the block's, flat on the face's
                     * plane, widened as the row's */
                    double b0[3] = {bx, (double)y, (double)z}, b1[3] = {bx + 1, y + 1.0, z + 1.0};
                    double lo[3], hi[3];
                    if (face & 1u)
                        b0[a] = b1[a];
                    else
                        b1[a] = b0[a];
                    grid_box(rc, b0, b1, lo, hi);
                    if (!box_seen(pl, lo, hi))
                        continue;
                }
                size_t bi = code >> 3;
                (void)rtp_rc_runs_add(&runs, bi, bi - base, y, z, face);
            }
        }
    rtp_rc_quads_upload(rc, rc->cull_tex, rc->cull, runs.n);
    return runs.n;
}

int rtp_rc_proxy_draw(struct rtp_rc *rc, const struct rtp_rc_view *v,
                      const struct rtp_frame_req *req, uint32_t x, uint32_t y, uint32_t w,
                      uint32_t h, bool *used, struct rtp_diag *diag)
{
    const struct prog *pg = &rc->proxy;
    double lo[3], hi[3], d2 = 0.0, far2 = 0.0, ra2 = 0.0, ua2 = 0.0;
    int r;
    assert(rc && v && req && used);
    const double *eye = v->eye, *ra = v->ra, *ua = v->ua;
    *used = false;
    if (rc->no_proxy || rc->nquads == 0)
        return 0;
    for (int a = 0; a < 3; a++) {
        double s = rc->spacing[a];
        lo[a] = ((double)rc->dlo[a] - PROXY_EPS - 1.0) * s;
        hi[a] =
            ((double)rc->dlo[a] + (double)rc->skip.dims[a] * rc->skip.block + PROXY_EPS + 1.0) * s;
        double e = eye[a] < lo[a] ? lo[a] - eye[a] : eye[a] > hi[a] ? eye[a] - hi[a] : 0.0;
        double g = fmax(fabs(eye[a] - lo[a]), fabs(eye[a] - hi[a]));
        d2 += e * e;
        far2 += g * g;
        ra2 += ra[a] * ra[a];
        ua2 += ua[a] * ua[a];
    }
    if (!(d2 > 0.0))
        return 0; /* eye inside: faces behind it would be clipped */
    if ((r = rtp_rc_dtarget_grow(rc, &rc->px, 3, req->width, req->height, "proxy", diag)))
        return r;
    GLfloat m[16];
    double row[4][4];
    rtp_rc_projection(v, req, x, y, w, h, d2, far2, ra2, ua2, m, row);
    /* the faces looking at the eye; a tile's, only those it may see */
    bool cull = !(rc->desc.defines && strstr(rc->desc.defines, "RTP_NO_PROXY_CULL"));
    bool tile = w != req->width || h != req->height;
    size_t nfaces = rc->nquads;
    if (cull &&
        (nfaces = pick_faces(rc, eye, (const double(*)[4])row, tile, w, h, diag)) == SIZE_MAX)
        return RTP_ENOMEM;

    const struct rtp_rc_faces f = {
        .prog = pg,
        .quads = cull ? rc->cull_tex : rc->quad_tex,
        .nfaces = nfaces,
        .gdim = rc->skip.dims,
        .block = (float)rc->skip.block,
        .eps = PROXY_EPS,
        .dlo = {(float)rc->dlo[0], (float)rc->dlo[1], (float)rc->dlo[2]},
        .vrlo = {-1e30f, -1e30f, -1e30f},
        .vrhi = {1e30f, 1e30f, 1e30f},
        .front = PROXY_FRONT,
        .what = "proxy",
    };
    rc->nfaces_drawn = nfaces;
    if ((r = rtp_rc_faces_draw(rc, &rc->px, &f, req, eye, w, h, m, diag)))
        return r;
    *used = true;
    return 0;
}
