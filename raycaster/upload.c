/* raycaster/upload: a brick onto the GPU: checks the brick, chooses the
 * texel format, converts what GL cannot take as it is (signed types, u8
 * widened to R16), uploads the 3D texture, and builds the min-max skip grid
 * and its Lipschitz-bound ("lip") texture. */
#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "raycaster/render_int.h"

/* the texel format of a voxel type */
struct tex_format {
    GLenum ifmt;      /* internal format */
    GLenum gtype;     /* type of the pixels handed to GL */
    float norm;       /* voxel -> texture units */
    const char *name; /* rtp_rc_texture_format */
};

/* the voxels as GL and the skip grid read them (after conversion) */
struct src {
    const void *voxels;
    enum rtp_voxel type;
    size_t vs, stride_y, stride_z;
};

/* Zero strides mean tightly packed rows and slices. */
static struct rtp_rc_brick brick_defaults(const struct rtp_rc_brick *b)
{
    struct rtp_rc_brick d = *b;
    if (d.stride_y == 0)
        d.stride_y = rtp_voxel_size(d.type) * d.size[0];
    if (d.stride_z == 0)
        d.stride_z = d.stride_y * d.size[1];
    return d;
}

/* The brick comes from a loader (a socket or shared memory): every size,
 * box, stride and the value mapping are checked here. */
static int check_brick(const struct rtp_rc_brick *b, struct rtp_diag *diag)
{
    size_t vs = rtp_voxel_size(b->type);
    if (vs == 0)
        return rtp_diag_set(diag, RTP_EINVAL, "brick: voxel type %d unsupported", (int)b->type);
    for (int a = 0; a < 3; a++) {
        if (b->size[a] == 0 || b->size[a] > RTP_VOLUME_DIM_MAX || b->inner_size[a] == 0 ||
            !(b->spacing[a] > 0.0f) || !isfinite(b->spacing[a]))
            return rtp_diag_set(diag, RTP_ERANGE,
                                "brick: axis %d: size %u, inner size %u, spacing %g", a, b->size[a],
                                b->inner_size[a], (double)b->spacing[a]);
        if (b->inner_origin[a] < b->origin[a] ||
            b->inner_origin[a] + b->inner_size[a] > b->origin[a] + b->size[a] ||
            b->origin[a] + b->size[a] > b->volume_sizes[a])
            return rtp_diag_set(diag, RTP_ERANGE,
                                "brick: axis %d: inner box %u+%u not inside delivered "
                                "box %u+%u inside volume %u",
                                a, b->inner_origin[a], b->inner_size[a], b->origin[a], b->size[a],
                                b->volume_sizes[a]);
    }
    if (b->stride_y < vs * b->size[0] || b->stride_z < b->stride_y * b->size[1] ||
        b->stride_y % vs || b->stride_z % b->stride_y)
        return rtp_diag_set(diag, RTP_EUNSUP,
                            "brick: strides %zu, %zu for %u x %u voxels of %zu bytes", b->stride_y,
                            b->stride_z, b->size[0], b->size[1], vs);
    if (!(b->scale != 0.0) || !isfinite(b->scale) || !isfinite(b->offset))
        return rtp_diag_set(diag, RTP_ERANGE, "brick: scale %g, offset %g", b->scale, b->offset);
    return 0;
}

static struct tex_format choose_format(const struct rtp_rc *rc, enum rtp_voxel type)
{
    struct tex_format t;
    switch (type) {
    case RTP_VOXEL_U8:
        /* llvmpipe filters R8 with 8-bit weights, which moves hits and
         * ruins derivatives; GL widens u8 to R16 exactly (x * 257) */
        t.ifmt = rc->desc.r8_textures ? GL_R8 : GL_R16;
        t.gtype = GL_UNSIGNED_BYTE;
        t.norm = 1.0f / 255.0f;
        t.name = rc->desc.r8_textures ? "r8" : "r16 (from u8)";
        break;
    case RTP_VOXEL_U16:
        t.ifmt = GL_R16;
        t.gtype = GL_UNSIGNED_SHORT;
        t.norm = 1.0f / 65535.0f;
        t.name = "r16";
        break;
    default:
        t.ifmt = GL_R32F;
        t.gtype = GL_FLOAT;
        t.norm = 1.0f;
        t.name = "r32f";
        break;
    }
    return t;
}

/* I8 and I16 have no UNORM texel that keeps their sign: converted to
 * packed F32 in rc->conv, which *s then describes. */
static int convert_signed(struct rtp_rc *rc, const struct rtp_rc_brick *b, struct src *s,
                          struct rtp_diag *diag)
{
    const uint32_t *size = b->size;
    size_t n = (size_t)size[0] * size[1] * size[2];
    float *o;
    if (rtp_grow((void **)&rc->conv, &rc->conv_cap, n * sizeof(float)))
        return rtp_diag_set(diag, RTP_ENOMEM, "brick: out of memory");
    o = rc->conv;
    for (uint32_t z = 0; z < size[2]; z++)
        for (uint32_t y = 0; y < size[1]; y++) {
            const uint8_t *row = (const uint8_t *)b->voxels + z * b->stride_z + y * b->stride_y;
            for (uint32_t x = 0; x < size[0]; x++) {
                if (b->type == RTP_VOXEL_I8) {
                    *o++ = (float)(int8_t)row[x];
                } else {
                    int16_t v;
                    memcpy(&v, row + 2 * x, 2);
                    *o++ = (float)v;
                }
            }
        }
    s->voxels = rc->conv;
    s->type = RTP_VOXEL_F32;
    s->stride_y = 4 * (size_t)size[0];
    s->stride_z = s->stride_y * size[1];
    s->vs = 4;
    return 0;
}

/* u8 into R16, widened here in slabs of about 1 MB (x * 257, what GL does):
 * GL's own conversion of the whole brick goes through a temporary image of
 * it, which set the peak RSS. */
static int upload_widened(struct rtp_rc *rc, const struct rtp_rc_brick *b,
                          const struct tex_format *t, bool same_tex, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    const uint32_t *size = b->size;
    size_t slice = (size_t)size[0] * size[1];
    uint32_t nz = (uint32_t)(((size_t)1 << 20) / (2 * slice));
    nz = nz < 1 ? 1 : nz > size[2] ? size[2] : nz;
    if (rtp_grow((void **)&rc->conv, &rc->conv_cap, 2 * slice * nz))
        return rtp_diag_set(diag, RTP_ENOMEM, "brick: out of memory");
    if (!same_tex)
        gl->TexImage3D(GL_TEXTURE_3D, 0, (GLint)t->ifmt, (GLsizei)size[0], (GLsizei)size[1],
                       (GLsizei)size[2], 0, GL_RED, GL_UNSIGNED_SHORT, NULL);
    gl->PixelStorei(GL_UNPACK_ROW_LENGTH, 0);
    gl->PixelStorei(GL_UNPACK_IMAGE_HEIGHT, 0);
    gl->PixelStorei(GL_UNPACK_ALIGNMENT, 2);
    for (uint32_t z0 = 0; z0 < size[2]; z0 += nz) {
        uint32_t n = size[2] - z0 < nz ? size[2] - z0 : nz;
        uint16_t *o = (uint16_t *)(void *)rc->conv;
        for (uint32_t z = z0; z < z0 + n; z++)
            for (uint32_t y = 0; y < size[1]; y++) {
                const uint8_t *row = (const uint8_t *)b->voxels + z * b->stride_z + y * b->stride_y;
                for (uint32_t x = 0; x < size[0]; x++)
                    *o++ = (uint16_t)(row[x] * 257u);
            }
        gl->TexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, (GLint)z0, (GLsizei)size[0], (GLsizei)size[1],
                          (GLsizei)n, GL_RED, GL_UNSIGNED_SHORT, rc->conv);
    }
    return 0;
}

/* The brick texture on unit 0, reusing its storage when format and size
 * are unchanged; on a GL error no brick is left. */
static int upload_texture(struct rtp_rc *rc, const struct rtp_rc_brick *b, const struct src *s,
                          const struct tex_format *t, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    const uint32_t *size = b->size;
    int r;
    assert(s->vs > 0 && s->stride_y > 0); /* check_brick saw to it */
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindTexture(GL_TEXTURE_3D, rc->vol_tex);
    gl->PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    gl->PixelStorei(GL_UNPACK_ROW_LENGTH, (GLint)(s->stride_y / s->vs));
    gl->PixelStorei(GL_UNPACK_IMAGE_HEIGHT, (GLint)(s->stride_z / s->stride_y));
    bool same_tex = rc->tex_ifmt == t->ifmt && memcmp(rc->tex_size, size, sizeof rc->tex_size) == 0;
    if (b->type == RTP_VOXEL_U8 && t->ifmt == GL_R16) {
        if ((r = upload_widened(rc, b, t, same_tex, diag)))
            return r;
    } else if (same_tex)
        gl->TexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, 0, (GLsizei)size[0], (GLsizei)size[1],
                          (GLsizei)size[2], GL_RED, t->gtype, s->voxels);
    else
        gl->TexImage3D(GL_TEXTURE_3D, 0, (GLint)t->ifmt, (GLsizei)size[0], (GLsizei)size[1],
                       (GLsizei)size[2], 0, GL_RED, t->gtype, s->voxels);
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
        return rtp_diag_set(diag, RTP_EGL, "brick: texture upload of %ux%ux%u %s failed", size[0],
                            size[1], size[2], t->name);
    }
    gl->Finish();
    rc->tex_ifmt = t->ifmt;
    memcpy(rc->tex_size, size, sizeof rc->tex_size);
    return 0;
}

/* The min-max skip grid of the brick and its lip texture on unit 2 (the
 * bounds live on the GPU only: freed here). */
static int upload_grid_and_lip(struct rtp_rc *rc, const struct src *s, const uint32_t size[3],
                               float norm, struct rtp_diag *diag)
{
    struct rtp_gl *gl = &rc->gl;
    int r = rtp_skip_build(&rc->skip, s->voxels, s->type, s->stride_y, s->stride_z, size,
                           rc->desc.block, norm);
    if (r) {
        rc->have_brick = false;
        return rtp_diag_set(diag, r, "brick: skip grid: out of memory");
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
    rc->grid_uploaded = false;
    return 0;
}

/* What the frames need to know of the brick now on the GPU. */
static void keep_brick(struct rtp_rc *rc, const struct rtp_rc_brick *b, float norm)
{
    rc->type = b->type;
    rc->norm = norm;
    memcpy(rc->dlo, b->origin, sizeof rc->dlo);
    memcpy(rc->dsize, b->size, sizeof rc->dsize);
    memcpy(rc->ilo, b->inner_origin, sizeof rc->ilo);
    memcpy(rc->isize, b->inner_size, sizeof rc->isize);
    memcpy(rc->vsizes, b->volume_sizes, sizeof rc->vsizes);
    memcpy(rc->spacing, b->spacing, sizeof rc->spacing);
    rc->scale = b->scale;
    rc->offset = b->offset;
    rc->have_brick = true;
}

int rtp_rc_upload(struct rtp_rc *rc, const struct rtp_rc_brick *brick, struct rtp_diag *diag)
{
    assert(rc && brick && brick->voxels);
    struct rtp_rc_brick b = brick_defaults(brick);
    struct tex_format t;
    struct src s;
    uint64_t t0;
    int r;

    if ((r = check_brick(&b, diag)))
        return r;
    if (rtp_ctx_make_current(rc->ctx))
        return rtp_diag_set(diag, RTP_EGL, "brick: cannot make the context current");
    t = choose_format(rc, b.type);
    rc->fmt = t.name;
    s.voxels = b.voxels;
    s.type = b.type;
    s.vs = rtp_voxel_size(b.type);
    s.stride_y = b.stride_y;
    s.stride_z = b.stride_z;

    t0 = rtp_now_us();
    if ((b.type == RTP_VOXEL_I8 || b.type == RTP_VOXEL_I16) &&
        (r = convert_signed(rc, &b, &s, diag)))
        return r;
    if ((r = upload_texture(rc, &b, &s, &t, diag)))
        return r;
    rc->ms_upload = rtp_rc_ms_since(t0);

    t0 = rtp_now_us();
    if ((r = upload_grid_and_lip(rc, &s, b.size, t.norm, diag)))
        return r;
    rc->ms_grid = rtp_rc_ms_since(t0);
    keep_brick(rc, &b, t.norm);
    return 0;
}

void rtp_rc_bind_brick(struct rtp_rc *rc)
{
    struct rtp_gl *gl = &rc->gl;
    gl->ActiveTexture(GL_TEXTURE5);
    gl->BindTexture(GL_TEXTURE_3D, rc->vol_tex);
    gl->ActiveTexture(GL_TEXTURE0);
    gl->BindTexture(GL_TEXTURE_3D, rc->vol_tex);
}
