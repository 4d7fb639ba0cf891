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
