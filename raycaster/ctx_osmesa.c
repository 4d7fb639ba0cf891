/* raycaster/ctx_osmesa: a headless core-profile GL context through OSMesa
 * (Mesa llvmpipe, no GPU and no X). Rendering goes to FBOs; the OSMesa
 * buffer is a 1x1 placeholder that only makes the context current. */
#include <stdlib.h>
#include <string.h>

#include <GL/osmesa.h>

#include "raycaster/raycaster.h"

struct rtp_ctx {
    OSMesaContext osm;
    unsigned char pixel[16];
    int glsl;
};

const char *rtp_ctx_kind(void)
{
    return "osmesa";
}

int rtp_ctx_list_devices(FILE *out, struct rtp_diag *diag)
{
    (void)diag;
    fprintf(out, "0: OSMesa (software, llvmpipe)\n");
    return 0;
}

static OSMesaContext create_version(int major, int minor)
{
    const int attribs[] = {
        OSMESA_FORMAT,
        OSMESA_RGBA,
        OSMESA_DEPTH_BITS,
        0,
        OSMESA_STENCIL_BITS,
        0,
        OSMESA_ACCUM_BITS,
        0,
        OSMESA_PROFILE,
        OSMESA_CORE_PROFILE,
        OSMESA_CONTEXT_MAJOR_VERSION,
        major,
        OSMESA_CONTEXT_MINOR_VERSION,
        minor,
        0,
    };
    return OSMesaCreateContextAttribs(attribs, NULL);
}

struct rtp_ctx *rtp_ctx_create(const struct rtp_ctx_desc *desc, struct rtp_diag *diag)
{
    struct rtp_ctx *c = calloc(1, sizeof *c);
    if (!c) {
        rtp_diag_set(diag, RTP_ENOMEM, "osmesa: out of memory");
        return NULL;
    }
    if (!desc || !desc->force_gl33) {
        c->osm = create_version(4, 5);
        c->glsl = 450;
    }
    if (!c->osm) {
        c->osm = create_version(3, 3);
        c->glsl = 330;
    }
    if (!c->osm) {
        rtp_diag_set(diag, RTP_EGL,
                     "osmesa: OSMesaCreateContextAttribs failed for a 4.5 "
                     "and a 3.3 core profile");
        goto out_free;
    }
    if (!OSMesaMakeCurrent(c->osm, c->pixel, GL_UNSIGNED_BYTE, 1, 1)) {
        rtp_diag_set(diag, RTP_EGL, "osmesa: OSMesaMakeCurrent failed");
        goto out_destroy;
    }
    return c;
out_destroy:
    OSMesaDestroyContext(c->osm);
out_free:
    free(c);
    return NULL;
}

void rtp_ctx_destroy(struct rtp_ctx **ctx)
{
    if (!ctx || !*ctx)
        return;
    if (OSMesaGetCurrentContext() == (*ctx)->osm)
        OSMesaMakeCurrent(NULL, NULL, 0, 0, 0);
    OSMesaDestroyContext((*ctx)->osm);
    free(*ctx);
    *ctx = NULL;
}

void *rtp_ctx_getproc(struct rtp_ctx *ctx, const char *name)
{
    OSMESAproc p;
    void *v;
    (void)ctx;
    p = OSMesaGetProcAddress(name);
    /* function pointer to object pointer: POSIX guarantees they convert */
    memcpy(&v, &p, sizeof v);
    return v;
}

int rtp_ctx_glsl_version(const struct rtp_ctx *ctx)
{
    return ctx->glsl;
}

int rtp_ctx_make_current(struct rtp_ctx *ctx)
{
    if (OSMesaGetCurrentContext() == ctx->osm)
        return 0;
    return OSMesaMakeCurrent(ctx->osm, ctx->pixel, GL_UNSIGNED_BYTE, 1, 1) ? 0 : RTP_EGL;
}
