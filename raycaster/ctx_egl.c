/* raycaster/ctx_egl: a headless core-profile GL context through EGL: a
 * device from EGL_EXT_device_enumeration (NVIDIA GPUs; --gpu N, under SLURM
 * SLURM_LOCALID mod ndevices), else Mesa's surfaceless platform. */
#include <stdlib.h>
#include <string.h>

#include <EGL/egl.h>
#include <EGL/eglext.h>

#include "raycaster/raycaster.h"

#ifndef EGL_PLATFORM_SURFACELESS_MESA
#define EGL_PLATFORM_SURFACELESS_MESA 0x31DD
#endif

struct rtp_ctx {
    EGLDisplay dpy;
    EGLContext egl;
    int glsl;
};

const char *rtp_ctx_kind(void)
{
    return "egl";
}

struct egl_procs {
    PFNEGLQUERYDEVICESEXTPROC query_devices;
    PFNEGLQUERYDEVICESTRINGEXTPROC query_device_string;
    PFNEGLGETPLATFORMDISPLAYEXTPROC get_platform_display;
};

static void load_procs(struct egl_procs *p)
{
    void (*f)(void);
    f = eglGetProcAddress("eglQueryDevicesEXT");
    memcpy(&p->query_devices, &f, sizeof f);
    f = eglGetProcAddress("eglQueryDeviceStringEXT");
    memcpy(&p->query_device_string, &f, sizeof f);
    f = eglGetProcAddress("eglGetPlatformDisplayEXT");
    memcpy(&p->get_platform_display, &f, sizeof f);
}

#define MAX_DEVICES 32

static int query_devices(const struct egl_procs *p, EGLDeviceEXT *devs)
{
    EGLint n = 0;
    if (!p->query_devices || !p->query_devices(MAX_DEVICES, devs, &n))
        return 0;
    return n;
}

static const char *device_name(const struct egl_procs *p, EGLDeviceEXT d)
{
    const char *s = NULL;
    if (p->query_device_string) {
#ifdef EGL_DRM_DEVICE_FILE_EXT
        s = p->query_device_string(d, EGL_DRM_DEVICE_FILE_EXT);
#endif
        if (!s)
            s = p->query_device_string(d, EGL_EXTENSIONS);
    }
    return s ? s : "(no name)";
}

int rtp_ctx_list_devices(FILE *out, struct rtp_diag *diag)
{
    struct egl_procs p;
    EGLDeviceEXT devs[MAX_DEVICES];
    int n;
    (void)diag;
    load_procs(&p);
    n = query_devices(&p, devs);
    for (int i = 0; i < n; i++)
        fprintf(out, "%d: %s\n", i, device_name(&p, devs[i]));
    fprintf(out, "surfaceless: Mesa EGL_PLATFORM_SURFACELESS_MESA%s\n", n ? " (fallback)" : "");
    return 0;
}

static int pick_device(const struct rtp_ctx_desc *desc, int n)
{
    const char *s;
    if (desc && desc->gpu_given)
        return desc->gpu;
    s = getenv("SLURM_LOCALID");
    if (s && *s && n > 0) {
        char *end;
        long v = strtol(s, &end, 10);
        if (*end == '\0' && v >= 0)
            return (int)(v % n);
    }
    return 0;
}

static EGLContext make_context(EGLDisplay dpy, int major, int minor)
{
    const EGLint attribs[] = {
        EGL_CONTEXT_MAJOR_VERSION,
        major,
        EGL_CONTEXT_MINOR_VERSION,
        minor,
        EGL_CONTEXT_OPENGL_PROFILE_MASK,
        EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
        EGL_NONE,
    };
    const EGLint cattr[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                            EGL_NONE};
    EGLConfig cfg = (EGLConfig)0;
    EGLint ncfg = 0;
    const char *ext = eglQueryString(dpy, EGL_EXTENSIONS);
    if (!(ext && strstr(ext, "EGL_KHR_no_config_context")))
        if (!eglChooseConfig(dpy, cattr, &cfg, 1, &ncfg) || ncfg < 1)
            return EGL_NO_CONTEXT;
    return eglCreateContext(dpy, cfg, EGL_NO_CONTEXT, attribs);
}

struct rtp_ctx *rtp_ctx_create(const struct rtp_ctx_desc *desc, struct rtp_diag *diag)
{
    struct egl_procs p;
    EGLDeviceEXT devs[MAX_DEVICES];
    const char *plat = getenv("EGL_PLATFORM");
    bool surfaceless = plat && strcmp(plat, "surfaceless") == 0;
    struct rtp_ctx *c = calloc(1, sizeof *c);
    EGLint maj, min;
    int n, gpu;

    if (!c) {
        rtp_diag_set(diag, RTP_ENOMEM, "egl: out of memory");
        return NULL;
    }
    load_procs(&p);
    if (!p.get_platform_display) {
        rtp_diag_set(diag, RTP_EGL, "egl: no eglGetPlatformDisplayEXT");
        goto out_free;
    }
    c->dpy = EGL_NO_DISPLAY;
    if (!surfaceless) {
        n = query_devices(&p, devs);
        gpu = pick_device(desc, n);
        if (desc && desc->gpu_given && (gpu < 0 || gpu >= n)) {
            rtp_diag_set(diag, RTP_ERANGE, "egl: --gpu %d but %d EGL device(s) found", gpu, n);
            goto out_free;
        }
        if (n > 0) {
            c->dpy = p.get_platform_display(EGL_PLATFORM_DEVICE_EXT, devs[gpu], NULL);
            if (c->dpy != EGL_NO_DISPLAY && !eglInitialize(c->dpy, &maj, &min))
                c->dpy = EGL_NO_DISPLAY;
        }
    }
    if (c->dpy == EGL_NO_DISPLAY) {
        c->dpy = p.get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
        if (c->dpy == EGL_NO_DISPLAY || !eglInitialize(c->dpy, &maj, &min)) {
            rtp_diag_set(diag, RTP_EGL,
                         "egl: no usable device and surfaceless platform "
                         "failed (eglGetError 0x%x)",
                         (unsigned)eglGetError());
            goto out_free;
        }
    }
    if (!eglBindAPI(EGL_OPENGL_API)) {
        rtp_diag_set(diag, RTP_EGL, "egl: eglBindAPI(EGL_OPENGL_API) failed");
        goto out_term;
    }
    if (!desc || !desc->force_gl33) {
        c->egl = make_context(c->dpy, 4, 5);
        c->glsl = 450;
    }
    if (c->egl == EGL_NO_CONTEXT) {
        c->egl = make_context(c->dpy, 3, 3);
        c->glsl = 330;
    }
    if (c->egl == EGL_NO_CONTEXT) {
        rtp_diag_set(diag, RTP_EGL,
                     "egl: eglCreateContext failed for 4.5 and 3.3 core "
                     "(eglGetError 0x%x)",
                     (unsigned)eglGetError());
        goto out_term;
    }
    if (!eglMakeCurrent(c->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, c->egl)) {
        rtp_diag_set(diag, RTP_EGL,
                     "egl: eglMakeCurrent without surface "
                     "failed (eglGetError 0x%x)",
                     (unsigned)eglGetError());
        goto out_ctx;
    }
    return c;
out_ctx:
    eglDestroyContext(c->dpy, c->egl);
out_term:
    eglTerminate(c->dpy);
out_free:
    free(c);
    return NULL;
}

void rtp_ctx_destroy(struct rtp_ctx **ctx)
{
    struct rtp_ctx *c;
    if (!ctx || !*ctx)
        return;
    c = *ctx;
    if (eglGetCurrentContext() == c->egl)
        eglMakeCurrent(c->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(c->dpy, c->egl);
    eglTerminate(c->dpy);
    free(c);
    *ctx = NULL;
}

void *rtp_ctx_getproc(struct rtp_ctx *ctx, const char *name)
{
    void (*f)(void) = eglGetProcAddress(name);
    void *v;
    (void)ctx;
    memcpy(&v, &f, sizeof v);
    return v;
}

int rtp_ctx_glsl_version(const struct rtp_ctx *ctx)
{
    return ctx->glsl;
}

int rtp_ctx_make_current(struct rtp_ctx *ctx)
{
    if (eglGetCurrentContext() == ctx->egl)
        return 0;
    return eglMakeCurrent(ctx->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx->egl) ? 0 : RTP_EGL;
}
