/* raycaster/program: the renderer's shader programs: joins the embedded
 * stages with a variant's #defines, compiles and links them, looks up the
 * uniforms and caches one program per variant. */
#include <assert.h>
#include <stdio.h>
#include <string.h>

#include "raycaster/render_int.h"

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
int rtp_rc_prog_build(struct rtp_rc *rc, const char *vert, const char *frag, unsigned variant,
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

    assert(rc && vert && frag && pg);
    if (!vs || !fs || rtp_shader_nlibs + 4 > 16)
        return rtp_diag_set(diag, RTP_EGL, "embedded shaders missing");
    snprintf(version, sizeof version, "#version %d core\n", rtp_ctx_glsl_version(rc->ctx));
    parts[0] = version;
    parts[1] = vs->text;
    v = compile(rc, GL_VERTEX_SHADER, parts, 2, vs->name, diag);
    if (!v)
        return RTP_EGL;
    snprintf(defines, sizeof defines, "%s%s%s%s%s%s%s%s%s",
             variant & V_CUBIC ? "#define RTP_CUBIC 1\n" : "",
             variant & V_SKIP ? "#define RTP_SKIP 1\n" : "",
             variant & V_HESS ? "#define RTP_HESS 1\n" : "",
             variant & V_COUNT ? "#define RTP_COUNT 1\n" : "",
             variant & V_PROXY ? "#define RTP_PROXY 1\n" : "",
             variant & V_WHOLE ? "#define RTP_WHOLE 1\n" : "",
             variant & V_ONE ? "#define RTP_ONE_LAYER 1\n" : "",
             variant & V_MULTI ? "#define RTP_MULTI 1\n" : "",
             variant & V_OCC ? "#define RTP_OCC 1\n" : "");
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

const struct prog *rtp_rc_prog_get(struct rtp_rc *rc, unsigned variant, struct rtp_diag *diag)
{
    assert(rc && variant < V_NUM);
    if (!rc->prog[variant].id &&
        rtp_rc_prog_build(rc, "fullscreen.vert", "raycast.frag", variant, &rc->prog[variant], diag))
        return NULL;
    return &rc->prog[variant];
}

void rtp_rc_prog_free(struct rtp_rc *rc)
{
    struct rtp_gl *gl = &rc->gl;
    if (rc->proxy.id)
        gl->DeleteProgram(rc->proxy.id);
    if (rc->rej_prog.id)
        gl->DeleteProgram(rc->rej_prog.id);
    for (int i = 0; i < V_NUM; i++)
        if (rc->prog[i].id)
            gl->DeleteProgram(rc->prog[i].id);
}
