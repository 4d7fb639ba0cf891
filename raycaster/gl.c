/* raycaster/gl: loads the GL entry-point table through the linked context
 * module's GetProcAddress. */
#include <string.h>

#include "raycaster/gl.h"

int rtp_gl_load(struct rtp_gl *gl, struct rtp_ctx *ctx, struct rtp_diag *diag)
{
    void *p;
    memset(gl, 0, sizeof *gl);
#define RTP_GL_LOAD(type, name)                                                                    \
    p = rtp_ctx_getproc(ctx, "gl" #name);                                                          \
    if (!p)                                                                                        \
        return rtp_diag_set(diag, RTP_EGL, "%s context: no entry point gl%s", rtp_ctx_kind(),      \
                            #name);                                                                \
    memcpy(&gl->name, &p, sizeof p);
    RTP_GL_FUNCS(RTP_GL_LOAD)
#undef RTP_GL_LOAD
    return 0;
}

/* Both context modules link this file. */
/* LeakSanitizer (make check SAN=address,...): Mesa and LLVM keep a few
 * allocations for the life of the process; only those are suppressed. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    return "leak:libOSMesa.so\nleak:libEGL_mesa.so\nleak:libgallium\n"
           "leak:libLLVM\nleak:libglapi.so\nleak:swrast_dri.so\n"
           "leak:libEGL.so\nleak:libGLdispatch.so\nleak:libOpenGL.so\n"
           "leak:kms_swrast_dri.so\n";
}
