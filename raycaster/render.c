/* raycaster/render: the in-process renderer (rtp_rc_*): owns the GL context,
 * the brick texture and skip grid, the layer render targets and the output
 * buffers; turns a FRAME_REQ and an assignment into one framelet's pixels. */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/gl.h"
#include "raycaster/skip.h"

#define MAX_LAYERS RTP_HITS_MAX

// clang-format off
#define UNIFORMS(X) \
    X(u_eye) X(u_f) X(u_ra) X(u_ua) X(u_img) X(u_tile) \
    X(u_rlo) X(u_rhi) X(u_blo) X(u_bhi) X(u_olo) X(u_ohi) \
    X(u_isp) X(u_sp) X(u_dlo) X(u_step) X(u_iso) X(u_first) \
    X(u_nlayers) X(u_shade) X(u_grid) X(u_gdim) X(u_igdim) X(u_block) X(u_iblock) \
    X(u_D) X(u_near) X(u_far) X(u_vol) X(u_voln) X(u_inv_dsize) X(u_lip) \
    X(u_proxy) X(u_quads) X(u_proj) X(u_eps) X(u_peye)
// clang-format on

/* shader variants: bits of the index */
enum {
    V_CUBIC = 1,
    V_SKIP = 2,
    V_HESS = 4,
    V_COUNT = 8,
    V_PROXY = 16,
    V_WHOLE = 32,
    V_ONE = 64, /* one layer: measured 3-7 % less CPU for Phong than 8 */
    V_NUM = 128
};

/* proxy faces are widened by this many voxels (ray rounding) */
#define PROXY_EPS 0.1f
/* winding of the faces seen from outside, after the y-mirroring projection */
#ifndef PROXY_FRONT
#define PROXY_FRONT GL_CW
#endif
#define QUAD_TEX_W 4096u
/* rows per glReadPixels band */
#define RB_ROWS 32u

struct prog {
    GLuint id;
    struct {
#define U_MEMBER(n) GLint n;
        UNIFORMS(U_MEMBER)
#undef U_MEMBER
    } u;
};

struct rtp_rc {
    struct rtp_ctx *ctx;
    struct rtp_gl gl;
    struct rtp_rc_desc desc;
    char err[512];
    struct prog prog[V_NUM];
    GLuint vao, vol_tex, grid_tex, lip_tex, fbo;
    GLuint vol_nearest; /* sampler object: the brick without filtering (unit 5) */
    GLuint rb[MAX_LAYERS];
    uint32_t fb_w, fb_h, fb_layers;
    /* brick */
    bool have_brick;
    enum rtp_voxel type;
    const char *fmt;
    float norm; /* voxel -> texture units */
    uint32_t dlo[3], dsize[3], ilo[3], isize[3], vsizes[3];
    uint32_t tex_size[3];
    GLenum tex_ifmt;
    float spacing[3];
    double scale, offset;
    struct rtp_skip skip;
    bool grid_uploaded;
    float *conv; /* I8/I16 -> F32 and repacking; per upload, grows */
    size_t conv_cap;
    double ms_upload, ms_grid;
    /* proxy geometry: exposed faces of non-below blocks per isovalue */
    bool no_proxy;
    struct prog proxy;
    GLuint quad_tex, proxy_tex, proxy_depth, proxy_fbo;
    uint32_t *quads; /* (block << 3) | face; grows per isovalue */
    size_t quads_cap, nquads;
    uint32_t quad_rows;  /* rows of quad_tex */
    uint32_t px_w, px_h; /* proxy target size */
    bool fbo_depth;      /* proxy_depth attached to fbo (early rejection) */
    /* outputs */
    uint32_t *rbuf; /* RGBA32UI readback, one layer */
    size_t rbuf_cap;
    uint8_t *bgr;
    float *depth, *curv;
    size_t out_pixels; /* capacity in pixels*layers */
};

static int fail(struct rtp_rc *rc, int code, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int fail(struct rtp_rc *rc, int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(rc->err, sizeof rc->err, fmt, ap);
    va_end(ap);
    return code;
}

const char *rtp_rc_error(const struct rtp_rc *rc)
{
    return rc->err;
}

void rtp_rc_set_count(struct rtp_rc *rc, bool on)
{
    rc->desc.count_fetches = on;
}

void rtp_rc_set_proxy(struct rtp_rc *rc, bool on)
{
    rc->no_proxy = !on;
}

const char *rtp_rc_texture_format(const struct rtp_rc *rc)
{
    return rc->fmt ? rc->fmt : "none";
}

static double ms_since(uint64_t t0)
{
    return (double)(rtp_now_us() - t0) / 1000.0;
}

static GLuint compile(struct rtp_rc *rc, GLenum kind, const char **parts, int nparts,
                      const char *name, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    GLuint sh = gl->CreateShader(kind);
    GLint ok = 0;
    gl->ShaderSource(sh, nparts, parts, NULL);
    gl->CompileShader(sh);
    gl->GetShaderiv(sh, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        gl->GetShaderInfoLog(sh, sizeof log, NULL, log);
        rtp_diag_set(diag, RTP_EGL, "shader %s does not compile: %s", name, log);
        gl->DeleteShader(sh);
        return 0;
    }
    return sh;
}

static const struct rtp_shader_src *stage(const char *name)
{
    for (size_t i = 0; i < rtp_shader_nstages; i++)
        if (strcmp(rtp_shader_stages[i].name, name) == 0)
            return &rtp_shader_stages[i];
    return NULL;
}

/* Joins "#version", the variant's #defines, the lib pieces (name order) and
 * the stage, as scripts/check-shaders.sh does. */
static int build_stage(struct rtp_rc *rc, const char *vert, const char *frag, unsigned variant,
                       struct prog *pg, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    char defines[256];
    const struct rtp_shader_src *vs = stage(vert);
    const struct rtp_shader_src *fs = stage(frag);
    const char *parts[16];
    char version[32];
    GLuint v = 0, f = 0;
    GLint ok = 0;
    int n = 0, rcode = 0;

    if (!vs || !fs || rtp_shader_nlibs + 4 > 16)
        return rtp_diag_set(diag, RTP_EGL, "embedded shaders missing");
    snprintf(version, sizeof version, "#version %d core\n", rtp_ctx_glsl_version(rc->ctx));
    parts[0] = version;
    parts[1] = vs->text;
    v = compile(rc, GL_VERTEX_SHADER, parts, 2, vs->name, diag);
    if (!v)
        return RTP_EGL;
    snprintf(defines, sizeof defines, "%s%s%s%s%s%s%s",
             variant & V_CUBIC ? "#define RTP_CUBIC 1\n" : "",
             variant & V_SKIP ? "#define RTP_SKIP 1\n" : "",
             variant & V_HESS ? "#define RTP_HESS 1\n" : "",
             variant & V_COUNT ? "#define RTP_COUNT 1\n" : "",
             variant & V_PROXY ? "#define RTP_PROXY 1\n" : "",
             variant & V_WHOLE ? "#define RTP_WHOLE 1\n" : "",
             variant & V_ONE ? "#define RTP_ONE_LAYER 1\n" : "");
    parts[n++] = version;
    parts[n++] = defines;
    if (rc->desc.defines)
        parts[n++] = rc->desc.defines;
    for (size_t i = 0; i < rtp_shader_nlibs; i++)
        parts[n++] = rtp_shader_libs[i].text;
    parts[n++] = fs->text;
    f = compile(rc, GL_FRAGMENT_SHADER, parts, n, fs->name, diag);
    if (!f) {
        rcode = RTP_EGL;
        goto out_v;
    }
    pg->id = gl->CreateProgram();
    gl->AttachShader(pg->id, v);
    gl->AttachShader(pg->id, f);
    gl->LinkProgram(pg->id);
    gl->GetProgramiv(pg->id, GL_LINK_STATUS, &ok);
    if (!ok) {
        char log[1024] = "";
        gl->GetProgramInfoLog(pg->id, sizeof log, NULL, log);
        rcode = rtp_diag_set(diag, RTP_EGL, "shader program does not link: %s", log);
        gl->DeleteProgram(pg->id);
        pg->id = 0;
        goto out_f;
    }
#define U_LOC(nm) pg->u.nm = gl->GetUniformLocation(pg->id, #nm);
    UNIFORMS(U_LOC)
#undef U_LOC
out_f:
    gl->DeleteShader(f);
out_v:
    gl->DeleteShader(v);
    return rcode;
}

static int build_program(struct rtp_rc *rc, unsigned variant, struct rtp_diag *diag)
{
    return build_stage(rc, "fullscreen.vert", "raycast.frag", variant, &rc->prog[variant], diag);
}

struct rtp_rc *rtp_rc_create(const struct rtp_rc_desc *desc, struct rtp_diag *diag)
{
    struct rtp_rc *rc = calloc(1, sizeof *rc);
    struct rtp_gl *gl;
    if (!rc) {
        rtp_diag_set(diag, RTP_ENOMEM, "raycaster: out of memory");
        return NULL;
    }
    if (desc)
        rc->desc = *desc;
    /* 3 measured fastest on the head phantom (2: more skip iterations,
     * 4 and 8: thicker active shells around the surface) */
    if (rc->desc.block == 0)
        rc->desc.block = 3;
    rc->ctx = rtp_ctx_create(&rc->desc.ctx, diag);
    if (!rc->ctx)
        goto out_free;
    if (rtp_gl_load(&rc->gl, rc->ctx, diag))
        goto out_ctx;
    gl = &rc->gl;
    /* the usual variant now; the others on first use */
    if (build_program(rc, V_CUBIC | V_SKIP | V_PROXY | V_WHOLE | V_ONE, diag) ||
        build_stage(rc, "proxy.vert", "proxy.frag", 0, &rc->proxy, diag))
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
    gl->GenTextures(1, &rc->proxy_tex);
    gl->GenRenderbuffers(1, &rc->proxy_depth);
    gl->GenFramebuffers(1, &rc->proxy_fbo);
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
        gl->DeleteTextures(1, &rc->vol_tex);
        gl->DeleteSamplers(1, &rc->vol_nearest);
        gl->DeleteTextures(1, &rc->grid_tex);
        gl->DeleteTextures(1, &rc->lip_tex);
        gl->DeleteVertexArrays(1, &rc->vao);
        gl->DeleteTextures(1, &rc->quad_tex);
        gl->DeleteTextures(1, &rc->proxy_tex);
        gl->DeleteRenderbuffers(1, &rc->proxy_depth);
        gl->DeleteFramebuffers(1, &rc->proxy_fbo);
        if (rc->proxy.id)
            gl->DeleteProgram(rc->proxy.id);
        for (int i = 0; i < V_NUM; i++)
            if (rc->prog[i].id)
                gl->DeleteProgram(rc->prog[i].id);
    }
    rtp_ctx_destroy(&rc->ctx);
    rtp_skip_free(&rc->skip);
    free(rc->conv);
    free(rc->quads);
    free(rc->rbuf);
    free(rc->bgr);
    free(rc->depth);
    free(rc->curv);
    free(rc);
    *rcp = NULL;
}

int rtp_rc_upload(struct rtp_rc *rc, const void *voxels, enum rtp_voxel type,
                  const uint32_t box_origin[3], const uint32_t box_size[3],
                  const uint32_t inner_origin[3], const uint32_t inner_size[3],
                  const uint32_t volume_sizes[3], const float spacing[3], double scale,
                  double offset)
{
    size_t vs = rtp_voxel_size(type);
    size_t sy = vs * box_size[0], sz = sy * box_size[1];
    return rtp_rc_upload_strided(rc, voxels, type, sy, sz, box_origin, box_size, inner_origin,
                                 inner_size, volume_sizes, spacing, scale, offset);
}

int rtp_rc_upload_strided(struct rtp_rc *rc, const void *voxels, enum rtp_voxel type,
                          size_t stride_y, size_t stride_z, const uint32_t box_origin[3],
                          const uint32_t box_size[3], const uint32_t inner_origin[3],
                          const uint32_t inner_size[3], const uint32_t volume_sizes[3],
                          const float spacing[3], double scale, double offset)
{
    struct rtp_gl *gl = &rc->gl;
    size_t vs = rtp_voxel_size(type);
    GLenum ifmt, fmt = GL_RED, gtype;
    const void *src = voxels;
    uint64_t t0;
    float norm;
    int r;

    if (vs == 0)
        return fail(rc, RTP_EINVAL, "brick: voxel type %d unsupported", (int)type);
    if (rtp_ctx_make_current(rc->ctx))
        return fail(rc, RTP_EGL, "brick: cannot make the context current");
    for (int a = 0; a < 3; a++) {
        if (box_size[a] == 0 || box_size[a] > RTP_VOLUME_DIM_MAX || inner_size[a] == 0 ||
            !(spacing[a] > 0.0f) || !isfinite(spacing[a]))
            return fail(rc, RTP_ERANGE, "brick: axis %d: size %u, inner size %u, spacing %g", a,
                        box_size[a], inner_size[a], (double)spacing[a]);
        if (inner_origin[a] < box_origin[a] ||
            inner_origin[a] + inner_size[a] > box_origin[a] + box_size[a] ||
            box_origin[a] + box_size[a] > volume_sizes[a])
            return fail(rc, RTP_ERANGE,
                        "brick: axis %d: inner box %u+%u not inside delivered "
                        "box %u+%u inside volume %u",
                        a, inner_origin[a], inner_size[a], box_origin[a], box_size[a],
                        volume_sizes[a]);
    }
    if (stride_y < vs * box_size[0] || stride_z < stride_y * box_size[1] || stride_y % vs ||
        stride_z % stride_y)
        return fail(rc, RTP_EUNSUP, "brick: strides %zu, %zu for %u x %u voxels of %zu bytes",
                    stride_y, stride_z, box_size[0], box_size[1], vs);
    if (!(scale != 0.0) || !isfinite(scale) || !isfinite(offset))
        return fail(rc, RTP_ERANGE, "brick: scale %g, offset %g", scale, offset);

    switch (type) {
    case RTP_VOXEL_U8:
        /* llvmpipe filters R8 with 8-bit weights, which moves hits and
         * ruins derivatives; GL widens u8 to R16 exactly (x * 257) */
        ifmt = rc->desc.r8_textures ? GL_R8 : GL_R16;
        gtype = GL_UNSIGNED_BYTE;
        norm = 1.0f / 255.0f;
        rc->fmt = rc->desc.r8_textures ? "r8" : "r16 (from u8)";
        break;
    case RTP_VOXEL_U16:
        ifmt = GL_R16;
        gtype = GL_UNSIGNED_SHORT;
        norm = 1.0f / 65535.0f;
        rc->fmt = "r16";
        break;
    default:
        ifmt = GL_R32F;
        gtype = GL_FLOAT;
        norm = 1.0f;
        rc->fmt = "r32f";
        break;
    }
    t0 = rtp_now_us();
    if (type == RTP_VOXEL_I8 || type == RTP_VOXEL_I16) {
        size_t n = (size_t)box_size[0] * box_size[1] * box_size[2];
        float *o;
        if (rtp_skip_grow((void **)&rc->conv, &rc->conv_cap, n * sizeof(float)))
            return fail(rc, RTP_ENOMEM, "brick: out of memory");
        o = rc->conv;
        for (uint32_t z = 0; z < box_size[2]; z++)
            for (uint32_t y = 0; y < box_size[1]; y++) {
                const uint8_t *row = (const uint8_t *)voxels + z * stride_z + y * stride_y;
                for (uint32_t x = 0; x < box_size[0]; x++) {
                    if (type == RTP_VOXEL_I8) {
                        *o++ = (float)(int8_t)row[x];
                    } else {
                        int16_t v;
                        memcpy(&v, row + 2 * x, 2);
                        *o++ = (float)v;
                    }
                }
            }
        src = rc->conv;
        stride_y = 4 * (size_t)box_size[0];
        stride_z = stride_y * box_size[1];
        vs = 4;
    }
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindTexture(GL_TEXTURE_3D, rc->vol_tex);
    gl->PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    gl->PixelStorei(GL_UNPACK_ROW_LENGTH, (GLint)(stride_y / vs));
    gl->PixelStorei(GL_UNPACK_IMAGE_HEIGHT, (GLint)(stride_z / stride_y));
    bool same_tex =
        rc->tex_ifmt == ifmt && memcmp(rc->tex_size, box_size, sizeof rc->tex_size) == 0;
    if (type == RTP_VOXEL_U8 && ifmt == GL_R16) {
        /* widened here in slabs of about 1 MB (x * 257, what GL does):
         * GL's own conversion of the whole brick goes through a temporary
         * image of it, which set the peak RSS */
        size_t slice = (size_t)box_size[0] * box_size[1];
        uint32_t nz = (uint32_t)(((size_t)1 << 20) / (2 * slice));
        nz = nz < 1 ? 1 : nz > box_size[2] ? box_size[2] : nz;
        if (rtp_skip_grow((void **)&rc->conv, &rc->conv_cap, 2 * slice * nz))
            return fail(rc, RTP_ENOMEM, "brick: out of memory");
        if (!same_tex)
            gl->TexImage3D(GL_TEXTURE_3D, 0, (GLint)ifmt, (GLsizei)box_size[0],
                           (GLsizei)box_size[1], (GLsizei)box_size[2], 0, fmt, GL_UNSIGNED_SHORT,
                           NULL);
        gl->PixelStorei(GL_UNPACK_ROW_LENGTH, 0);
        gl->PixelStorei(GL_UNPACK_IMAGE_HEIGHT, 0);
        gl->PixelStorei(GL_UNPACK_ALIGNMENT, 2);
        for (uint32_t z0 = 0; z0 < box_size[2]; z0 += nz) {
            uint32_t n = box_size[2] - z0 < nz ? box_size[2] - z0 : nz;
            uint16_t *o = (uint16_t *)(void *)rc->conv;
            for (uint32_t z = z0; z < z0 + n; z++)
                for (uint32_t y = 0; y < box_size[1]; y++) {
                    const uint8_t *row = (const uint8_t *)voxels + z * stride_z + y * stride_y;
                    for (uint32_t x = 0; x < box_size[0]; x++)
                        *o++ = (uint16_t)(row[x] * 257u);
                }
            gl->TexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, (GLint)z0, (GLsizei)box_size[0],
                              (GLsizei)box_size[1], (GLsizei)n, fmt, GL_UNSIGNED_SHORT, rc->conv);
        }
    } else if (same_tex)
        gl->TexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, 0, (GLsizei)box_size[0], (GLsizei)box_size[1],
                          (GLsizei)box_size[2], fmt, gtype, src);
    else
        gl->TexImage3D(GL_TEXTURE_3D, 0, (GLint)ifmt, (GLsizei)box_size[0], (GLsizei)box_size[1],
                       (GLsizei)box_size[2], 0, fmt, gtype, src);
    gl->PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    gl->PixelStorei(GL_UNPACK_ROW_LENGTH, 0);
    gl->PixelStorei(GL_UNPACK_IMAGE_HEIGHT, 0);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_BASE_LEVEL, 0);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAX_LEVEL, 0);
    if (gl->GetError() != GL_NO_ERROR) {
        rc->have_brick = false;
        rc->tex_ifmt = 0;
        return fail(rc, RTP_EGL, "brick: texture upload of %ux%ux%u %s failed", box_size[0],
                    box_size[1], box_size[2], rc->fmt);
    }
    gl->Finish();
    rc->ms_upload = ms_since(t0);
    rc->tex_ifmt = ifmt;
    memcpy(rc->tex_size, box_size, sizeof rc->tex_size);

    t0 = rtp_now_us();
    r = rtp_skip_build(&rc->skip, src,
                       type == RTP_VOXEL_I8 || type == RTP_VOXEL_I16 ? RTP_VOXEL_F32 : type,
                       stride_y, stride_z, box_size, rc->desc.block, norm);
    if (r) {
        rc->have_brick = false;
        return fail(rc, r, "brick: skip grid: out of memory");
    }
    gl->ActiveTexture(GL_TEXTURE2);
    gl->BindTexture(GL_TEXTURE_3D, rc->lip_tex);
    gl->TexImage3D(GL_TEXTURE_3D, 0, GL_RGBA32F, (GLsizei)rc->skip.dims[0],
                   (GLsizei)rc->skip.dims[1], (GLsizei)rc->skip.dims[2], 0, GL_RGBA, GL_FLOAT,
                   rc->skip.lip);
    free(rc->skip.lip); /* on the GPU now */
    rc->skip.lip = NULL;
    rc->skip.lip_cap = 0;
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_BASE_LEVEL, 0);
    gl->TexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAX_LEVEL, 0);
    gl->ActiveTexture(GL_TEXTURE0);
    rc->ms_grid = ms_since(t0);
    rc->grid_uploaded = false;

    rc->type = type;
    rc->norm = norm;
    memcpy(rc->dlo, box_origin, sizeof rc->dlo);
    memcpy(rc->dsize, box_size, sizeof rc->dsize);
    memcpy(rc->ilo, inner_origin, sizeof rc->ilo);
    memcpy(rc->isize, inner_size, sizeof rc->isize);
    memcpy(rc->vsizes, volume_sizes, sizeof rc->vsizes);
    memcpy(rc->spacing, spacing, sizeof rc->spacing);
    rc->scale = scale;
    rc->offset = offset;
    rc->have_brick = true;
    return 0;
}

/* The brick on unit 0 (filtered: the march) and on unit 5 (the nearest
 * sampler object: single texels), leaving unit 0 active. */
static void bind_brick(struct rtp_rc *rc)
{
    struct rtp_gl *gl = &rc->gl;
    gl->ActiveTexture(GL_TEXTURE5);
    gl->BindTexture(GL_TEXTURE_3D, rc->vol_tex);
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindTexture(GL_TEXTURE_3D, rc->vol_tex);
}

static int ensure_targets(struct rtp_rc *rc, uint32_t w, uint32_t h, uint32_t nlayers)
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
            return fail(rc, RTP_EGL, "render targets %ux%u x%u incomplete", nw, nh, nl);
    }
    if (rtp_skip_grow((void **)&rc->rbuf, &rc->rbuf_cap,
                      (size_t)w * (h < RB_ROWS ? h : RB_ROWS) * 16))
        return fail(rc, RTP_ENOMEM, "readback buffer: out of memory");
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
        if (!b || !d || !c)
            return fail(rc, RTP_ENOMEM, "framelet buffers: out of memory");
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
    for (size_t z = 0; z < gz; z++)
        for (size_t y = 0; y < gy; y++)
            for (size_t x = 0, i = (z * gy + y) * gx; x < gx; x++, i++) {
                if (below(c[i]))
                    continue;
                if (n + 6 > cap) {
                    size_t nc = 2 * cap > n + 6 + QUAD_TEX_W ? 2 * cap : n + 6 + QUAD_TEX_W;
                    nc = nc / QUAD_TEX_W * QUAD_TEX_W;
                    if (rtp_skip_grow((void **)&rc->quads, &rc->quads_cap, nc * sizeof(uint32_t)))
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
    rc->nquads = n;
    return 0;
}

static int upload_grid(struct rtp_rc *rc, float iso_tex, double *ms)
{
    struct rtp_gl *gl = &rc->gl;
    uint64_t t0 = rtp_now_us();
    if (rc->skip.iso_valid && rc->skip.iso == iso_tex && rc->grid_uploaded) {
        *ms = 0.0;
        return 0;
    }
    if (rtp_skip_classify(&rc->skip, iso_tex) || build_quads(rc))
        return fail(rc, RTP_ENOMEM, "skip grid classification: out of memory");
    gl->ActiveTexture(GL_TEXTURE4);
    gl->BindTexture(GL_TEXTURE_2D, rc->quad_tex);
    gl->PixelStorei(GL_UNPACK_ALIGNMENT, 4);
    rc->quad_rows = (uint32_t)((rc->nquads + QUAD_TEX_W - 1) / QUAD_TEX_W);
    if (rc->quad_rows)
        gl->TexImage2D(GL_TEXTURE_2D, 0, GL_R32UI, (GLsizei)QUAD_TEX_W, (GLsizei)rc->quad_rows, 0,
                       GL_RED_INTEGER, GL_UNSIGNED_INT, rc->quads);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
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
        return fail(rc, RTP_EGL, "skip grid upload failed");
    rc->grid_uploaded = true;
    *ms = ms_since(t0);
    return 0;
}

/* The proxy pass: per pixel of the w x h target, the distance along the
 * pixel's ray to the nearest exposed face of a non-below block. False (no
 * proxy this frame) when the eye is near or inside the grid. */
static int draw_proxy(struct rtp_rc *rc, const double eye[3], const double f[3], const double ra[3],
                      const double ua[3], const struct rtp_frame_req *req, uint32_t x, uint32_t y,
                      uint32_t w, uint32_t h, bool *used)
{
    struct rtp_gl *gl = &rc->gl;
    const struct prog *pg = &rc->proxy;
    double lo[3], hi[3], d2 = 0.0, far2 = 0.0, ra2 = 0.0, ua2 = 0.0;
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
    if (w > rc->px_w || h > rc->px_h) {
        uint32_t nw = w > rc->px_w ? w : rc->px_w;
        uint32_t nh = h > rc->px_h ? h : rc->px_h;
        gl->ActiveTexture(GL_TEXTURE3);
        gl->BindTexture(GL_TEXTURE_2D, rc->proxy_tex);
        gl->TexImage2D(GL_TEXTURE_2D, 0, GL_R32F, (GLsizei)nw, (GLsizei)nh, 0, GL_RED, GL_FLOAT,
                       NULL);
        gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        gl->ActiveTexture(GL_TEXTURE0);
        gl->BindRenderbuffer(GL_RENDERBUFFER, rc->proxy_depth);
        gl->RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, (GLsizei)nw, (GLsizei)nh);
        gl->BindFramebuffer(GL_FRAMEBUFFER, rc->proxy_fbo);
        gl->FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, rc->proxy_tex,
                                 0);
        gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER,
                                    rc->proxy_depth);
        rc->px_w = nw;
        rc->px_h = nh;
        if (gl->CheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
            return fail(rc, RTP_EGL, "proxy target %ux%u incomplete", nw, nh);
    }
    /* world -> clip: X = (p-e).ra/|ra|^2, Y = (p-e).ua/|ua|^2 and z =
     * (p-e).f give the pixel's ndc (X/z, Y/z) of docs/CONVENTIONS.md; the
     * viewport is the tile; near: every face point on a pixel ray is at
     * least the distance to the box away, so z >= that times cos */
    double nearz = 0.5 * sqrt(d2) / sqrt(1.0 + ra2 + ua2);
    double farz = 1.01 * sqrt(far2) + 1.0;
    double kx = (double)req->width / w, ky = (double)req->height / h;
    double cx = kx - 2.0 * x / w - 1.0, cy = ky - 2.0 * y / h - 1.0;
    double A = (farz + nearz) / (farz - nearz), B = -2.0 * farz * nearz / (farz - nearz);
    double row[4][4];
    for (int a = 0; a < 3; a++) {
        row[0][a] = kx * ra[a] / ra2 + cx * f[a];
        row[1][a] = -ky * ua[a] / ua2 + cy * f[a];
        row[2][a] = A * f[a];
        row[3][a] = f[a];
    }
    for (int r = 0; r < 4; r++)
        row[r][3] = -(row[r][0] * eye[0] + row[r][1] * eye[1] + row[r][2] * eye[2]);
    row[2][3] += B;
    GLfloat m[16]; /* column-major */
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++)
            m[4 * c + r] = (GLfloat)row[r][c];

    const GLfloat far_t[4] = {FLT_MAX, 0, 0, 0}, one = 1.0f;
    const GLenum buf0 = GL_COLOR_ATTACHMENT0;
    gl->BindFramebuffer(GL_FRAMEBUFFER, rc->proxy_fbo);
    gl->DrawBuffers(1, &buf0);
    gl->Viewport(0, 0, (GLsizei)w, (GLsizei)h);
    gl->ClearBufferfv(GL_COLOR, 0, far_t);
    gl->ClearBufferfv(GL_DEPTH, 0, &one);
    gl->UseProgram(pg->id);
    gl->UniformMatrix4fv(pg->u.u_proj, 1, GL_FALSE, m);
    gl->Uniform1i(pg->u.u_quads, 4);
    gl->Uniform3i(pg->u.u_gdim, (GLint)rc->skip.dims[0], (GLint)rc->skip.dims[1],
                  (GLint)rc->skip.dims[2]);
    gl->Uniform1f(pg->u.u_block, (float)rc->skip.block);
    gl->Uniform1f(pg->u.u_eps, PROXY_EPS);
    gl->Uniform3f(pg->u.u_dlo, (float)rc->dlo[0], (float)rc->dlo[1], (float)rc->dlo[2]);
    gl->Uniform3f(pg->u.u_sp, rc->spacing[0], rc->spacing[1], rc->spacing[2]);
    gl->Uniform3f(pg->u.u_peye, (float)eye[0], (float)eye[1], (float)eye[2]);
    gl->ActiveTexture(GL_TEXTURE4);
    gl->BindTexture(GL_TEXTURE_2D, rc->quad_tex);
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindVertexArray(rc->vao);
    gl->Enable(GL_DEPTH_TEST);
    gl->DepthFunc(GL_LESS);
    /* a ray enters the union of the (widened) non-below blocks through a
     * face looking at it: back faces cannot be the first entry */
    gl->Enable(GL_CULL_FACE);
    gl->CullFace(GL_BACK);
    gl->FrontFace(PROXY_FRONT);
    gl->DrawArrays(GL_TRIANGLES, 0, (GLsizei)(6 * rc->nquads));
    gl->Disable(GL_CULL_FACE);
    gl->Disable(GL_DEPTH_TEST);
    if (gl->GetError() != GL_NO_ERROR)
        return fail(rc, RTP_EGL, "frame %llu: proxy pass failed",
                    (unsigned long long)req->frame_id);
    *used = true;
    return 0;
}

int rtp_rc_render(struct rtp_rc *rc, const struct rtp_frame_req *req,
                  const struct rtp_assign *assign, struct rtp_rc_out *out)
{
    struct rtp_gl *gl = &rc->gl;
    double f[3], up[3], r[3], u[3], eye[3], a, aspect;
    float rlo[3], rhi[3], olo[3], ohi[3], blo[3], bhi[3], isp[3];
    uint32_t x = 0, y = 0, w, h, nlayers, first;
    bool object = req->decomp == RTP_DECOMP_OBJECT;
    double diag2 = 0.0, m[3], rho, dist, iso_tex;
    uint64_t t0;
    int rcode;

    memset(out, 0, sizeof *out);
    if (!rc->have_brick)
        return fail(rc, RTP_EINVAL, "render: no brick uploaded");
    if (rtp_ctx_make_current(rc->ctx))
        return fail(rc, RTP_EGL, "render: cannot make the context current");
    if (req->width == 0 || req->height == 0 || req->width > RTP_IMAGE_DIM_MAX ||
        req->height > RTP_IMAGE_DIM_MAX)
        return fail(rc, RTP_ERANGE, "frame %llu: image %ux%u", (unsigned long long)req->frame_id,
                    req->width, req->height);
    if (req->nth < 1 || req->nth > RTP_HITS_MAX)
        return fail(rc, RTP_ERANGE, "frame %llu: nth %u not in 1..%d",
                    (unsigned long long)req->frame_id, req->nth, RTP_HITS_MAX);
    if (!(req->step > 0.0f) || req->step > 8.0f)
        return fail(rc, RTP_ERANGE, "frame %llu: step %g not in (0, 8]",
                    (unsigned long long)req->frame_id, (double)req->step);
    if (req->shade <= RTP_SHADE_UNKNOWN || req->shade >= RTP_SHADE_COUNT)
        return fail(rc, RTP_ERANGE, "frame %llu: shade %u", (unsigned long long)req->frame_id,
                    req->shade);
    w = req->width;
    h = req->height;
    if (object) {
        nlayers = req->nth;
        first = 1;
    } else {
        nlayers = 1;
        first = req->nth;
        if (assign) {
            x = assign->box[0];
            y = assign->box[1];
            w = assign->box[2];
            h = assign->box[3];
            if (w == 0 || h == 0 || x + w > req->width || y + h > req->height)
                return fail(rc, RTP_ERANGE, "frame %llu: tile %u,%u %ux%u outside %ux%u",
                            (unsigned long long)req->frame_id, x, y, w, h, req->width, req->height);
        }
    }
    for (int i = 0; i < 3; i++) {
        eye[i] = req->eye[i];
        f[i] = (double)req->center[i] - req->eye[i];
        up[i] = req->up[i];
    }
    if (!normalize(f))
        return fail(rc, RTP_ERANGE, "frame %llu: eye equals center",
                    (unsigned long long)req->frame_id);
    cross(f, up, r);
    if (!normalize(r))
        return fail(rc, RTP_ERANGE, "frame %llu: up parallel to the view",
                    (unsigned long long)req->frame_id);
    cross(r, f, u);
    if (!(req->fov_deg > 0.0f && req->fov_deg < 180.0f))
        return fail(rc, RTP_ERANGE, "frame %llu: fov %g", (unsigned long long)req->frame_id,
                    (double)req->fov_deg);
    a = tan(req->fov_deg * M_PI / 360.0);
    aspect = (double)req->width / req->height;

    for (int i = 0; i < 3; i++) {
        uint32_t ro = req->region_origin[i], rs = req->region_size[i];
        double s = rc->spacing[i];
        uint32_t bo, bs;
        if (rs == 0 || ro + rs > rc->vsizes[i])
            return fail(rc, RTP_ERANGE, "frame %llu: region axis %d %u+%u outside volume %u",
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
            return fail(rc, RTP_ERANGE, "frame %llu: brick axis %d outside region %u+%u",
                        (unsigned long long)req->frame_id, i, ro, rs);
        if (bo < rc->dlo[i] || bo + bs > rc->dlo[i] + rc->dsize[i])
            return fail(rc, RTP_ERANGE,
                        "frame %llu: axis %d needs voxels %u+%u but the brick "
                        "holds %u+%u",
                        (unsigned long long)req->frame_id, i, bo, bs, rc->dlo[i], rc->dsize[i]);
        rlo[i] = (float)(ro * s);
        rhi[i] = (float)((ro + rs) * s);
        blo[i] = (float)(bo * s);
        bhi[i] = (float)((bo + bs) * s);
        olo[i] = bo == ro ? -1e30f : (float)bo;
        ohi[i] = bo + bs == ro + rs ? 1e30f : (float)(bo + bs);
        isp[i] = (float)(1.0 / s);
        m[i] = 0.5 * (rlo[i] + (double)rhi[i]);
        diag2 += ((double)rhi[i] - rlo[i]) * ((double)rhi[i] - rlo[i]);
    }
    rho = 0.5 * sqrt(diag2);
    dist = sqrt((m[0] - eye[0]) * (m[0] - eye[0]) + (m[1] - eye[1]) * (m[1] - eye[1]) +
                (m[2] - eye[2]) * (m[2] - eye[2]));
    iso_tex = ((req->iso - rc->offset) / rc->scale) * rc->norm;

    if ((rcode = ensure_targets(rc, w, h, nlayers)))
        return rcode;
    bool skip = !(req->flags & RTP_FRAME_NO_SKIP);
    if (skip && (rcode = upload_grid(rc, (float)iso_tex, &out->ms_skip)))
        return rcode;

    bool proxy = false, whole = true;
    for (int i = 0; i < 3; i++)
        whole = whole && olo[i] == -1e30f && ohi[i] == 1e30f;
    t0 = rtp_now_us();
    if (skip) {
        double ra[3], ua[3];
        for (int i = 0; i < 3; i++) {
            ra[i] = r[i] * aspect * a;
            ua[i] = u[i] * a;
        }
        if ((rcode = draw_proxy(rc, eye, f, ra, ua, req, x, y, w, h, &proxy)))
            return rcode;
    }
    double ms_proxy = ms_since(t0);
    unsigned variant = (req->filter != RTP_FILTER_TRILINEAR ? V_CUBIC : 0) | (skip ? V_SKIP : 0) |
                       (proxy ? V_PROXY : 0) | (whole ? V_WHOLE : 0) |
                       (req->shade >= RTP_SHADE_CURV_MEAN ? V_HESS : 0) |
                       (rc->desc.count_fetches ? V_COUNT : 0) | (nlayers == 1 ? V_ONE : 0);
    if (!rc->prog[variant].id) {
        struct rtp_diag d = {{0}};
        if (build_program(rc, variant, &d))
            return fail(rc, RTP_EGL, "%s", d.msg);
    }
    const struct prog *pg = &rc->prog[variant];
    gl->UseProgram(pg->id);
    gl->Uniform3f(pg->u.u_eye, (float)eye[0], (float)eye[1], (float)eye[2]);
    gl->Uniform3f(pg->u.u_f, (float)f[0], (float)f[1], (float)f[2]);
    gl->Uniform3f(pg->u.u_ra, (float)(r[0] * aspect * a), (float)(r[1] * aspect * a),
                  (float)(r[2] * aspect * a));
    gl->Uniform3f(pg->u.u_ua, (float)(u[0] * a), (float)(u[1] * a), (float)(u[2] * a));
    gl->Uniform2i(pg->u.u_img, (GLint)req->width, (GLint)req->height);
    gl->Uniform2i(pg->u.u_tile, (GLint)x, (GLint)y);
    gl->Uniform3f(pg->u.u_rlo, rlo[0], rlo[1], rlo[2]);
    gl->Uniform3f(pg->u.u_rhi, rhi[0], rhi[1], rhi[2]);
    gl->Uniform3f(pg->u.u_blo, blo[0], blo[1], blo[2]);
    gl->Uniform3f(pg->u.u_bhi, bhi[0], bhi[1], bhi[2]);
    gl->Uniform3f(pg->u.u_olo, olo[0], olo[1], olo[2]);
    gl->Uniform3f(pg->u.u_ohi, ohi[0], ohi[1], ohi[2]);
    gl->Uniform3f(pg->u.u_isp, isp[0], isp[1], isp[2]);
    gl->Uniform3f(pg->u.u_dlo, (float)rc->dlo[0], (float)rc->dlo[1], (float)rc->dlo[2]);
    gl->Uniform3f(pg->u.u_inv_dsize, 1.0f / (float)rc->dsize[0], 1.0f / (float)rc->dsize[1],
                  1.0f / (float)rc->dsize[2]);
    gl->Uniform1f(pg->u.u_step, req->step);
    gl->Uniform1f(pg->u.u_iso, (float)iso_tex);
    gl->Uniform1i(pg->u.u_first, (GLint)first);
    gl->Uniform1i(pg->u.u_nlayers, (GLint)nlayers);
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
    gl->Uniform1f(pg->u.u_D, (float)(0.1 * sqrt(diag2)));
    gl->Uniform1f(pg->u.u_near, (float)fmax(dist - rho, 0.0));
    gl->Uniform1f(pg->u.u_far, (float)(dist + rho));
    bind_brick(rc);
    gl->ActiveTexture(GL_TEXTURE1);
    gl->BindTexture(GL_TEXTURE_3D, rc->grid_tex);
    gl->ActiveTexture(GL_TEXTURE2);
    gl->BindTexture(GL_TEXTURE_3D, rc->lip_tex);
    gl->ActiveTexture(GL_TEXTURE3);
    gl->BindTexture(GL_TEXTURE_2D, rc->proxy_tex);
    gl->ActiveTexture(GL_TEXTURE0);

    GLenum bufs[MAX_LAYERS];
    for (uint32_t l = 0; l < MAX_LAYERS; l++)
        bufs[l] = l < nlayers ? GL_COLOR_ATTACHMENT0 + l : GL_NONE;
    /* early rejection: the proxy pass left depth < 1 exactly where it wrote
     * a face distance; elsewhere the shader would discard anyway, so the
     * full-screen triangle (at depth 1) passes GREATER only there and
     * llvmpipe skips the shader for 4x4 blocks without a face (not with the
     * fetch counter, which writes every pixel) */
    bool zreject = proxy && !rc->desc.count_fetches &&
                   !(rc->desc.defines && strstr(rc->desc.defines, "RTP_NO_EARLYZ"));
    gl->BindFramebuffer(GL_FRAMEBUFFER, rc->fbo);
    if (zreject != rc->fbo_depth) {
        /* attached only while used: a smaller proxy target would clip */
        gl->FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER,
                                    zreject ? rc->proxy_depth : 0);
        rc->fbo_depth = zreject;
    }
    gl->DrawBuffers((GLsizei)rc->fb_layers, bufs);
    gl->Viewport(0, 0, (GLsizei)w, (GLsizei)h);
    gl->BindVertexArray(rc->vao);
    t0 = rtp_now_us();
    /* "no hit" everywhere: the shader discards rays without a first hit */
    const GLuint none[4] = {0x7f800000u, 0, 0, 0}; /* +inf depth, black */
    for (uint32_t l = 0; l < nlayers; l++)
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
    gl->Finish();
    out->ms_render = ms_since(t0) + ms_proxy;
    if (gl->GetError() != GL_NO_ERROR)
        return fail(rc, RTP_EGL, "frame %llu: draw failed", (unsigned long long)req->frame_id);

    t0 = rtp_now_us();
    size_t px = (size_t)w * h;
    bool curv = req->shade == RTP_SHADE_CURV_RAW;
    double fetches = 0.0;
    gl->PixelStorei(GL_PACK_ALIGNMENT, 4);
    for (uint32_t l = 0; l < nlayers; l++)
        for (uint32_t y0 = 0; y0 < h; y0 += RB_ROWS) {
            /* in bands of rows: the RGBA32UI staging buffer stays small */
            uint32_t nr = h - y0 < RB_ROWS ? h - y0 : RB_ROWS;
            size_t p0 = (size_t)y0 * w, pn = p0 + (size_t)nr * w;
            const uint32_t *p = rc->rbuf;
            uint8_t *bgr = rc->bgr + l * px * 3;
            float *dep = rc->depth + l * px;
            float *cv = rc->curv + l * px * 2;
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
            }
        }
    if (gl->GetError() != GL_NO_ERROR)
        return fail(rc, RTP_EGL, "frame %llu: readback failed", (unsigned long long)req->frame_id);
    out->ms_readback = ms_since(t0);
    out->x = x;
    out->y = y;
    out->w = w;
    out->h = h;
    out->nlayers = nlayers;
    out->has_curv = curv;
    out->bgr = rc->bgr;
    out->depth = rc->depth;
    out->curv = rc->curv;
    out->fetches_per_pixel = rc->desc.count_fetches ? fetches / (double)px : 0;
    out->ms_upload = rc->ms_upload;
    out->ms_grid = rc->ms_grid;
    out->proxy = proxy;
    out->proxy_faces = proxy ? rc->nquads : 0;
    return 0;
}

int rtp_rc_probe(struct rtp_rc *rc, const float *pts, uint32_t n, bool trilinear, float *out)
{
    struct rtp_gl *gl = &rc->gl;
    struct rtp_diag d = {{0}};
    struct prog pg = {0};
    GLuint tex = 0, prog;
    float *p4 = NULL;
    uint32_t *rb = NULL;
    int r = 0;

    if (!rc->have_brick || n == 0 || n > RTP_IMAGE_DIM_MAX)
        return fail(rc, RTP_EINVAL, "probe: no brick or n = %u", n);
    if (rtp_ctx_make_current(rc->ctx))
        return fail(rc, RTP_EGL, "probe: cannot make the context current");
    if (build_stage(rc, "fullscreen.vert", "probe.frag", V_CUBIC, &pg, &d))
        return fail(rc, RTP_EGL, "%s", d.msg);
    prog = pg.id;
    p4 = calloc((size_t)n * 4, sizeof *p4);
    rb = calloc((size_t)n * 4, sizeof *rb);
    if (!p4 || !rb) {
        r = fail(rc, RTP_ENOMEM, "probe: out of memory");
        goto out;
    }
    for (uint32_t i = 0; i < n; i++)
        memcpy(p4 + 4 * i, pts + 3 * i, 3 * sizeof *p4);
    if ((r = ensure_targets(rc, n, 1, 3)))
        goto out;
    gl->GenTextures(1, &tex);
    gl->ActiveTexture(GL_TEXTURE3);
    gl->BindTexture(GL_TEXTURE_2D, tex);
    gl->TexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, (GLsizei)n, 1, 0, GL_RGBA, GL_FLOAT, p4);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    gl->TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    bind_brick(rc);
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
        r = fail(rc, RTP_EGL, "probe: GL error");
out:
    if (tex)
        gl->DeleteTextures(1, &tex);
    gl->DeleteProgram(prog);
    free(p4);
    free(rb);
    return r;
}
