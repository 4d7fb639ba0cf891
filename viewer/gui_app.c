/* viewer/gui_app: rtp-viewer's window: GLFW + GLEW (OpenGL 3.3 core), the
 * newest frame as a letterboxed texture, the seed's sliders, navigator and
 * information drawn with stb_easy_font, input, screenshots, trace and stats
 * files. Frames come through viewer/driver, polled without waiting. */
#include <assert.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <GL/glew.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-prototypes"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wpedantic"
#include <stb/stb_easy_font.h>
#pragma GCC diagnostic pop

#include "proto/net.h"
#include "viewer/driver.h"
#include "viewer/gui.h"
#include "viewer/view.h"

#define MAX_VERTS 120000
#define DISCONNECT_US 1500000u
#define DEGRADED_RETRIES 3         /* asks for a degraded newest frame again (take_frame) */
#define DEGRADED_RETRY_US 5000000u /* ... and for this long after the first of a run */
#define PI_F 3.14159265358979f
#define STR_(x) #x
#define STR(x) STR_(x)
#define RTP_GUI_SURF_MAX_TEXT STR(RTP_SURF_MAX)

struct vtx {
    float x, y, u, v;
    uint8_t c[4];
};

enum drag_kind { DRAG_NONE = 0, DRAG_ROTATE, DRAG_PAN, DRAG_SLIDER, DRAG_NAV };

struct gui {
    struct rtp_gui_desc d;         /* defaults resolved (gui_def) */
    const struct rtp_view_opts *o; /* &d.view: the flags rtp-snap shares */
    GLFWwindow *win;
    struct rtp_driver *drv;
    bool ready, inited;
    uint64_t t_start_us;
    struct rtp_volume_info vi; /* copy; hist points to hist_cols' source */
    float hist_cols[256];      /* histogram per iso-slider pixel column */
    int hist_ncols;

    /* render state the FRAME_REQs carry */
    struct rtp_gui_cam cam;
    struct rtp_gui_surfs surfs; /* isovalues, opacities, colours; the selected one */
    uint32_t nth;
    uint8_t shade, decomp, filter;
    uint32_t origin[3], size[3];
    float radius; /* whole volume's bounding sphere, world */

    /* interaction */
    bool gui_visible, help_visible;
    enum drag_kind drag;
    int drag_button;
    enum rtp_gui_widget drag_widget;
    int nav_axis, hover_axis;
    double mx, my, mx0, my0;
    bool have_cursor; /* mx, my came from a cursor event */
    uint32_t drag_origin0;
    uint64_t last_wheel_us;
    bool dirty, last_lowres, want_shot;
    struct rtp_gui_layout layout;
    struct rtp_gui_nav nav;

    /* frames */
    GLuint tex;
    uint32_t tex_w, tex_h;
    bool have_frame;
    uint64_t shown_id;
    uint8_t shown_flags;
    bool shown_lowres;
    uint32_t shown_nmissing;
    uint32_t shown_missing[8];
    uint64_t last_frame_us, last_alive_us;
    uint64_t frames_shown, reqs_sent;
    uint32_t lowres_w, lowres_h; /* size of the last preview requested */
    uint64_t last_req_id;        /* the newest FRAME_REQ sent */
    unsigned retries;            /* degraded frames asked again since the
                                    last complete one */
    uint64_t retry_from_us;      /* when the first of them was asked again */
    uint64_t degraded_retries;
    struct {
        uint64_t id, t_us;
        bool lowres;
    } sent[16];         /* recent requests */
    float lat_ms[2][8]; /* recent latencies: [0] full, [1] previews */
    int nlat[2], lat_pos[2];
    char errmsg[256];
    uint64_t errmsg_us;

    /* rates */
    uint64_t redraws, rate_t0_us, rate_redraws0, rate_frames0;
    float fps_render, fps_redraw;
    uint64_t stats_due_us;

    /* GL */
    GLuint prog, vao, vbo;
    GLint u_win, u_use_tex;
    int fb_w, fb_h, win_w, win_h;
    struct vtx verts[MAX_VERTS];
    int nverts;
    char textbuf[1 << 16];

    /* files */
    FILE *trace;
    struct rtp_frame_req trace_req;
    unsigned shots, shot_seq; /* taken; next file number to try */
    char last_shot[512];
    uint8_t *shot_buf;
    size_t shot_cap;
};

/* ---- small helpers ------------------------------------------------------ */

static double now_s(const struct gui *g)
{
    return (double)(rtp_now_us() - g->t_start_us) * 1e-6;
}

static void set_error(struct gui *g, const char *msg)
{
    size_t n = strlen(msg);
    if (n >= sizeof g->errmsg)
        n = sizeof g->errmsg - 1;
    memcpy(g->errmsg, msg, n);
    g->errmsg[n] = 0;
    g->errmsg_us = rtp_now_us();
    fprintf(stderr, "rtp-viewer: %s\n", msg);
}

/* ---- drawing primitives -------------------------------------------------- */

static void push(struct gui *g, float x, float y, float u, float v, const uint8_t c[4])
{
    if (g->nverts >= MAX_VERTS)
        return;
    struct vtx *p = &g->verts[g->nverts++];
    p->x = x;
    p->y = y;
    p->u = u;
    p->v = v;
    memcpy(p->c, c, 4);
}

static void quad(struct gui *g, float p[4][2], const uint8_t c[4])
{
    if (g->nverts + 6 > MAX_VERTS)
        return;
    static const int ix[6] = {0, 1, 2, 0, 2, 3};
    for (int i = 0; i < 6; i++)
        push(g, p[ix[i]][0], p[ix[i]][1], 0, 0, c);
}

static void rect(struct gui *g, float x, float y, float w, float h, const uint8_t c[4])
{
    float p[4][2] = {{x, y}, {x + w, y}, {x + w, y + h}, {x, y + h}};
    quad(g, p, c);
}

static void frame_rect(struct gui *g, float x, float y, float w, float h, float t,
                       const uint8_t c[4])
{
    rect(g, x, y, w, t, c);
    rect(g, x, y + h - t, w, t, c);
    rect(g, x, y, t, h, c);
    rect(g, x + w - t, y, t, h, c);
}

static void line(struct gui *g, const float a[2], const float b[2], float w, const uint8_t c[4])
{
    float dx = b[0] - a[0], dy = b[1] - a[1];
    float l = sqrtf(dx * dx + dy * dy);
    if (l < 1e-3f)
        return;
    float nx = -dy / l * 0.5f * w, ny = dx / l * 0.5f * w;
    float p[4][2] = {{a[0] + nx, a[1] + ny},
                     {b[0] + nx, b[1] + ny},
                     {b[0] - nx, b[1] - ny},
                     {a[0] - nx, a[1] - ny}};
    quad(g, p, c);
}

static float text_width(const struct gui *g, const char *s)
{
    return (float)stb_easy_font_width((char *)s) * g->layout.scale;
}

/* Text at (x, y) top-left, scale s. */
static void text(struct gui *g, float x, float y, float s, const char *str, const uint8_t c[4])
{
    int nq = stb_easy_font_print(0, 0, (char *)str, NULL, g->textbuf, (int)sizeof g->textbuf);
    for (int q = 0; q < nq; q++) {
        float p[4][2];
        for (int k = 0; k < 4; k++) {
            float v[2];
            memcpy(v, g->textbuf + (size_t)(q * 4 + k) * 16, sizeof v);
            p[k][0] = x + v[0] * s;
            p[k][1] = y + v[1] * s;
        }
        quad(g, p, c);
    }
}

/* Text with a dark backdrop for legibility over the picture. */
static void label(struct gui *g, float x, float y, const char *str, const uint8_t c[4])
{
    static const uint8_t bg[4] = {0, 0, 0, 140};
    float k = g->layout.scale;
    rect(g, x - 2 * k, y - k, text_width(g, str) + 4 * k, 10 * k, bg);
    text(g, x, y, k, str, c);
}

/* ---- GL setup ------------------------------------------------------------- */

static const char *vs_src = "#version 330 core\n"
                            "layout(location = 0) in vec2 a_pos;\n"
                            "layout(location = 1) in vec2 a_uv;\n"
                            "layout(location = 2) in vec4 a_col;\n"
                            "uniform vec2 u_win;\n"
                            "out vec2 v_uv;\n"
                            "out vec4 v_col;\n"
                            "void main() {\n"
                            "    v_uv = a_uv;\n"
                            "    v_col = a_col;\n"
                            "    gl_Position = vec4(2.0 * a_pos.x / u_win.x - 1.0,\n"
                            "                       1.0 - 2.0 * a_pos.y / u_win.y, 0.0, 1.0);\n"
                            "}\n";

static const char *fs_src =
    "#version 330 core\n"
    "in vec2 v_uv;\n"
    "in vec4 v_col;\n"
    "uniform sampler2D u_tex;\n"
    "uniform int u_use_tex;\n"
    "out vec4 o_col;\n"
    "void main() {\n"
    "    o_col = u_use_tex != 0 ? vec4(texture(u_tex, v_uv).rgb, 1.0) : v_col;\n"
    "}\n";

static GLuint compile(GLenum type, const char *src, struct rtp_diag *diag)
{
    GLuint s = glCreateShader(type);
    GLint ok = 0;
    glShaderSource(s, 1, &src, NULL);
    glCompileShader(s);
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        char log[512];
        glGetShaderInfoLog(s, sizeof log, NULL, log);
        rtp_diag_set(diag, RTP_EGL, "built-in %s shader: %s",
                     type == GL_VERTEX_SHADER ? "vertex" : "fragment", log);
        glDeleteShader(s);
        return 0;
    }
    return s;
}

static int gl_setup(struct gui *g, struct rtp_diag *diag)
{
    GLuint vs = compile(GL_VERTEX_SHADER, vs_src, diag);
    GLuint fs = vs ? compile(GL_FRAGMENT_SHADER, fs_src, diag) : 0;
    GLint ok = 0;
    if (!fs) {
        glDeleteShader(vs);
        return RTP_EGL;
    }
    g->prog = glCreateProgram();
    glAttachShader(g->prog, vs);
    glAttachShader(g->prog, fs);
    glLinkProgram(g->prog);
    glDeleteShader(vs);
    glDeleteShader(fs);
    glGetProgramiv(g->prog, GL_LINK_STATUS, &ok);
    if (!ok)
        return rtp_diag_set(diag, RTP_EGL, "built-in shaders do not link");
    g->u_win = glGetUniformLocation(g->prog, "u_win");
    g->u_use_tex = glGetUniformLocation(g->prog, "u_use_tex");
    glUseProgram(g->prog);
    glUniform1i(glGetUniformLocation(g->prog, "u_tex"), 0);

    glGenVertexArrays(1, &g->vao);
    glBindVertexArray(g->vao);
    glGenBuffers(1, &g->vbo);
    glBindBuffer(GL_ARRAY_BUFFER, g->vbo);
    glBufferData(GL_ARRAY_BUFFER, sizeof g->verts, NULL, GL_STREAM_DRAW);
    glEnableVertexAttribArray(0);
    /* GL takes buffer offsets as pointers */
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(struct vtx),
                          (void *)offsetof(struct vtx, x)); // NOLINT(performance-no-int-to-ptr)
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, sizeof(struct vtx),
                          (void *)offsetof(struct vtx, u)); // NOLINT(performance-no-int-to-ptr)
    glEnableVertexAttribArray(2);
    glVertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(struct vtx),
                          (void *)offsetof(struct vtx, c)); // NOLINT(performance-no-int-to-ptr)

    glGenTextures(1, &g->tex);
    glBindTexture(GL_TEXTURE_2D, g->tex);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    if (glGetError() != GL_NO_ERROR)
        return rtp_diag_set(diag, RTP_EGL, "OpenGL setup failed");
    return 0;
}

static void gl_teardown(struct gui *g)
{
    if (g->tex)
        glDeleteTextures(1, &g->tex);
    if (g->vbo)
        glDeleteBuffers(1, &g->vbo);
    if (g->vao)
        glDeleteVertexArrays(1, &g->vao);
    if (g->prog)
        glDeleteProgram(g->prog);
}

/* ---- render state ----------------------------------------------------------- */

static void region_centre(const struct gui *g, float m[3])
{
    for (int i = 0; i < 3; i++)
        m[i] = ((float)g->origin[i] + 0.5f * (float)g->size[i]) * g->vi.spacing[i];
}

static float region_radius(const struct gui *g)
{
    float r2 = 0.0f;
    for (int i = 0; i < 3; i++) {
        float e = (float)g->size[i] * g->vi.spacing[i];
        r2 += 0.25f * e * e;
    }
    return sqrtf(r2);
}

/* Camera from the driver's default view (so rtp-snap and rtp-viewer open
 * on the same picture), else our own oblique one. */
static void reset_camera(struct gui *g)
{
    struct rtp_view v;
    memset(&v, 0, sizeof v);
    rtp_gui_cam_reset(&g->cam, region_radius(g), g->cam.fov_deg);
    rtp_driver_default_view(g->drv, &v);
    float e[3], m[3], c[3], dist = 0.0f;
    region_centre(g, m);
    for (int i = 0; i < 3; i++) {
        c[i] = g->o->have_center ? g->o->view.center[i] : m[i];
        e[i] = g->o->have_eye ? g->o->view.eye[i] - c[i] : v.eye[i] - v.center[i];
        dist += e[i] * e[i];
    }
    dist = sqrtf(dist);
    if (dist > 0.0f && isfinite(dist)) {
        g->cam.pitch = asinf(fmaxf(-1.0f, fminf(1.0f, e[2] / dist)));
        g->cam.yaw = atan2f(e[0], -e[1]);
        if (g->o->have_eye) {
            g->cam.dist = dist;
        } else { /* keep the driver's framing, scaled to our field of view */
            g->cam.dist =
                dist * sinf(v.fov_deg * PI_F / 360.0f) / sinf(g->cam.fov_deg * PI_F / 360.0f);
        }
    }
    for (int i = 0; i < 3; i++)
        g->cam.pan[i] = c[i] - m[i];
}

/* The iso slider's data range, never empty. */
static void iso_range(const struct gui *g, double *lo, double *hi)
{
    *lo = g->vi.range[0];
    *hi = g->vi.range[1] > *lo ? g->vi.range[1] : *lo + 1.0;
}

/* Bins VOLUME_INFO's histogram (served values) into ncols columns over the
 * iso slider's data range, log-scaled to 0..1. */
static void bin_histogram(struct gui *g, const struct rtp_volume_info *vi, int ncols)
{
    double lo = vi->range[0], hi = vi->range[1];
    float mx = 0.0f;
    if (ncols > 256)
        ncols = 256;
    memset(g->hist_cols, 0, sizeof g->hist_cols);
    g->hist_ncols = 0;
    if (!vi->hist || vi->nbins == 0 || !(hi > lo) || ncols < 1)
        return;
    for (uint32_t b = 0; b < vi->nbins; b++) {
        uint32_t c;
        memcpy(&c, vi->hist + 4 * (size_t)b, 4);
        double served = vi->hist_lo + (vi->hist_hi - vi->hist_lo) * ((double)b + 0.5) / vi->nbins;
        double data = vi->offset + vi->scale * served;
        int col = (int)((data - lo) / (hi - lo) * ncols);
        if (col >= 0 && col < ncols)
            g->hist_cols[col] += (float)c;
    }
    for (int i = 0; i < ncols; i++) {
        g->hist_cols[i] = logf(1.0f + g->hist_cols[i]);
        mx = fmaxf(mx, g->hist_cols[i]);
    }
    for (int i = 0; mx > 0.0f && i < ncols; i++)
        g->hist_cols[i] /= mx;
    g->hist_ncols = ncols;
}

static void init_state(struct gui *g)
{
    const struct rtp_volume_info *vi = rtp_driver_volume(g->drv);
    struct rtp_view v;
    g->vi = *vi;
    g->vi.hist = NULL;                    /* binned once into hist_cols below */
    rtp_view_opts_view(g->o, g->drv, &v); /* the first view, as rtp-snap's */
    rtp_gui_surfs_init(&g->surfs, v.surf, v.nsurf, vi->range[0], vi->range[1]);
    g->nth = v.nth;
    g->shade = (uint8_t)v.shade;
    g->filter = (uint8_t)v.filter;
    g->decomp = (uint8_t)v.decomp;
    memcpy(g->size, v.region_size, sizeof g->size);
    memcpy(g->origin, v.region_origin, sizeof g->origin);
    rtp_gui_region_clamp(g->origin, g->size, vi->sizes);
    float r2 = 0.0f;
    for (int i = 0; i < 3; i++) {
        float e = (float)vi->sizes[i] * vi->spacing[i];
        r2 += 0.25f * e * e;
    }
    g->radius = sqrtf(r2);
    g->cam.fov_deg = v.fov_deg;
    reset_camera(g);
    bin_histogram(g, vi, 64);
    g->inited = true;
    g->dirty = true;
}

static void fill_view(const struct gui *g, struct rtp_view *v, bool lowres)
{
    float m[3];
    memset(v, 0, sizeof *v);
    region_centre(g, m);
    rtp_gui_cam_pose(&g->cam, m, v->eye, v->center, v->up);
    v->fov_deg = g->cam.fov_deg;
    v->width = (uint32_t)(g->fb_w > 0 ? g->fb_w : 1);
    v->height = (uint32_t)(g->fb_h > 0 ? g->fb_h : 1);
    if (lowres) {
        rtp_gui_lowres_size(v->width, v->height, g->d.lowres_div, &v->width, &v->height);
        v->flags |= RTP_FRAME_LOWRES;
    }
    v->nsurf = g->surfs.n;
    memcpy(v->surf, g->surfs.s, sizeof v->surf);
    v->nth = g->nth;
    v->shade = (enum rtp_shade)g->shade;
    v->filter = (enum rtp_filter)g->filter;
    v->decomp = (enum rtp_decomp)g->decomp;
    v->step = g->o->view.step;
    v->deadline_ms = g->o->view.deadline_ms; /* 0: the driver's policy */
    memcpy(v->region_origin, g->origin, sizeof v->region_origin);
    memcpy(v->region_size, g->size, sizeof v->region_size);
}

/* The request's surfaces as trace fields: nsurf= and comma lists iso=,
 * opacity=, color= (hex, rtp-snap's --color form). */
static void trace_surfs(char *out, size_t cap, const struct rtp_frame_req *r)
{
    char iso[4 * RTP_SURF_MAX * 20], op[RTP_SURF_MAX * 8], col[RTP_SURF_MAX * 8];
    size_t ni = 0, no = 0, nc = 0;
    iso[0] = op[0] = col[0] = 0;
    for (uint32_t i = 0; i < r->nsurf && i < RTP_SURF_MAX; i++) {
        char hex[7];
        rtp_gui_surf_hex(r->surf[i].rgb, hex);
        ni += (size_t)snprintf(iso + ni, sizeof iso - ni, "%s%.5f", i ? "," : "",
                               (double)r->surf[i].iso);
        no += (size_t)snprintf(op + no, sizeof op - no, "%s%.3f", i ? "," : "",
                               (double)r->surf[i].opacity);
        nc += (size_t)snprintf(col + nc, sizeof col - nc, "%s%s", i ? "," : "", hex);
    }
    snprintf(out, cap, "nsurf=%u iso=%s opacity=%s color=%s", r->nsurf, iso, op, col);
}

static void trace_req(struct gui *g, const struct rtp_view *v, uint64_t id)
{
    struct rtp_frame_req *r = &g->trace_req;
    struct rtp_diag diag;
    char surfs[512];
    if (!g->trace)
        return;
    if (rtp_driver_build_req(g->drv, v, id, r, &diag) != 0) {
        fprintf(g->trace, "frame=%llu error=%s\n", (unsigned long long)id, diag.msg);
        fflush(g->trace);
        return;
    }
    trace_surfs(surfs, sizeof surfs, r);
    fprintf(g->trace,
            "t=%.3f frame=%llu w=%u h=%u flags=%u eye=%.5f,%.5f,%.5f "
            "center=%.5f,%.5f,%.5f up=%.5f,%.5f,%.5f fov=%.3f %s nth=%u "
            "shade=%s filter=%s decomp=%s step=%.3f origin=%u,%u,%u "
            "size=%u,%u,%u deadline=%u nassign=%u\n",
            now_s(g), (unsigned long long)id, r->width, r->height, r->flags, r->eye[0], r->eye[1],
            r->eye[2], r->center[0], r->center[1], r->center[2], r->up[0], r->up[1], r->up[2],
            r->fov_deg, surfs, r->nth, rtp_shade_name(r->shade), rtp_filter_name(r->filter),
            rtp_decomp_name(r->decomp), r->step, r->region_origin[0], r->region_origin[1],
            r->region_origin[2], r->region_size[0], r->region_size[1], r->region_size[2],
            r->deadline_ms, r->nassign);
    fflush(g->trace);
}

/* Median latency (submit -> shown, ms) of recent complete frames of one
 * kind; 0 when none came back yet. */
static float median_latency(const struct gui *g, bool lowres)
{
    int k = lowres ? 1 : 0;
    float v[8];
    memcpy(v, g->lat_ms[k], (size_t)g->nlat[k] * sizeof v[0]);
    return rtp_driver_median(v, (uint32_t)g->nlat[k]);
}

static bool interacting(const struct gui *g, uint64_t now)
{
    return g->drag != DRAG_NONE || now - g->last_wheel_us < 200000u;
}

/* Sends a FRAME_REQ when the state changed (or a preview must be followed
 * by the full picture) and the in-flight window has room. */
static void maybe_submit(struct gui *g, uint64_t now)
{
    bool lowres = !g->d.no_lowres && interacting(g, now);
    struct rtp_view v;
    struct rtp_diag diag;
    uint64_t id = 0;
    if (!g->ready || !(g->dirty || (g->last_lowres && !lowres)))
        return;
    if (g->fb_w <= 0 || g->fb_h <= 0)
        return; /* minimised: nothing to show it in */
    if (!rtp_driver_can_submit(g->drv))
        return;
    fill_view(g, &v, lowres);
    int rc = rtp_driver_submit(g->drv, &v, &id, &diag);
    if (rc == RTP_ETIMEOUT)
        return;
    if (rc != 0) {
        set_error(g, diag.msg);
        g->dirty = false;
        return;
    }
    g->sent[id % 16].id = id;
    g->sent[id % 16].t_us = now;
    g->sent[id % 16].lowres = lowres;
    g->reqs_sent++;
    g->last_req_id = id;
    g->dirty = false;
    g->last_lowres = lowres;
    if (lowres) {
        g->lowres_w = v.width;
        g->lowres_h = v.height;
    }
    trace_req(g, &v, id);
}

/* ---- frames ----------------------------------------------------------------- */

static void take_frame(struct gui *g, uint64_t now)
{
    const struct rtp_frame *f = rtp_driver_frame(g->drv, NULL);
    if (!f || (g->have_frame && f->frame_id <= g->shown_id))
        return;
    glBindTexture(GL_TEXTURE_2D, g->tex);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    if (f->width != g->tex_w || f->height != g->tex_h) {
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, (GLsizei)f->width, (GLsizei)f->height, 0, GL_BGR,
                     GL_UNSIGNED_BYTE, f->bgr);
        g->tex_w = f->width;
        g->tex_h = f->height;
    } else {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, (GLsizei)f->width, (GLsizei)f->height, GL_BGR,
                        GL_UNSIGNED_BYTE, f->bgr);
    }
    if (g->sent[f->frame_id % 16].id == f->frame_id && !(f->flags & RTP_FRAME_DEGRADED)) {
        int k = g->sent[f->frame_id % 16].lowres ? 1 : 0;
        g->lat_ms[k][g->lat_pos[k]] = (float)(now - g->sent[f->frame_id % 16].t_us) * 1e-3f;
        g->lat_pos[k] = (g->lat_pos[k] + 1) % 8;
        if (g->nlat[k] < 8)
            g->nlat[k]++;
    }
    g->have_frame = true;
    g->shown_id = f->frame_id;
    g->shown_flags = f->flags;
    /* a preview is smaller than the window it was asked for */
    g->shown_lowres = (int)f->width < g->fb_w / 2 || (int)f->height < g->fb_h / 2;
    g->shown_nmissing = f->nmissing;
    for (uint32_t i = 0; i < f->nmissing && i < 8; i++)
        g->shown_missing[i] = f->missing[i];
    g->last_frame_us = now;
    g->frames_shown++;
    /* The adaptive deadline is learnt from the recent frames, so the first
     * frame of a costlier state can miss it: on the 64^3 head at 160x160
     * (tests/gui/gui_pipeline.sh) the frame after adding a second surface
     * got the 71 ms learnt from one surface, came back without its
     * framelet, and the repeat (97 ms) was complete; with the 2 cores
     * shared by other test runs one repeat in 5 runs came back degraded
     * too (the driver backs its deadline off after each). Ask again for
     * the newest full frame when it is degraded, up to DEGRADED_RETRIES
     * times, and for DEGRADED_RETRY_US after the first: on a cold shader
     * cache (a fresh install, CI) the raycaster builds the two-surface
     * program for longer than three backed-off deadlines, and the frame
     * stayed degraded (gui_pipeline.sh check 10 on a fresh clone with an
     * empty MESA_SHADER_CACHE_DIR). A pipeline that stays degraded is not
     * asked again until it delivers a complete frame. */
    if (!(f->flags & RTP_FRAME_DEGRADED)) {
        g->retries = 0;
    } else if ((g->retries < DEGRADED_RETRIES || now - g->retry_from_us < DEGRADED_RETRY_US) &&
               f->frame_id == g->last_req_id && !g->last_lowres && !g->dirty) {
        if (!g->retries)
            g->retry_from_us = now;
        g->retries++;
        g->dirty = true;
        g->degraded_retries++;
    }
}

/* ---- input ------------------------------------------------------------------ */

static void apply_slider(struct gui *g, enum rtp_gui_widget w, float x)
{
    int i = rtp_gui_slider_index(w);
    double lo, hi;
    if (i < 0)
        return;
    const struct rtp_gui_rect *t = &g->layout.slider[i];
    iso_range(g, &lo, &hi);
    if (w == RTP_GUI_W_ISO) {
        g->dirty |= rtp_gui_surfs_set_iso(&g->surfs, rtp_gui_slider_value(t, lo, hi, x), lo, hi);
    } else if (w == RTP_GUI_W_OPACITY) {
        g->dirty |= rtp_gui_surfs_set_opacity(&g->surfs, rtp_gui_slider_value(t, 0, 1, x));
    } else if (w == RTP_GUI_W_NTH) {
        uint32_t n = (uint32_t)lround(rtp_gui_slider_value(t, 1, RTP_HITS_MAX, x));
        g->dirty |= n != g->nth;
        g->nth = n;
    } else {
        int a = i - rtp_gui_slider_index(RTP_GUI_W_SIZE_X);
        uint32_t s = (uint32_t)lround(rtp_gui_slider_value(t, 1, g->vi.sizes[a], x));
        if (s != g->size[a]) {
            rtp_gui_region_resize(g->origin, g->size, g->vi.sizes, a, s);
            g->dirty = true;
        }
    }
}

static void update_nav(struct gui *g)
{
    float r[3], u[3];
    rtp_gui_cam_basis(&g->cam, r, u);
    rtp_gui_nav_compute(&g->nav, &g->layout.nav, r, u, g->vi.sizes, g->vi.spacing, g->origin,
                        g->size);
}

static void on_button(GLFWwindow *win, int button, int action, int mods)
{
    struct gui *g = glfwGetWindowUserPointer(win);
    if (!g->inited)
        return;
    if (action == GLFW_RELEASE) {
        if (button == g->drag_button)
            g->drag = DRAG_NONE;
        return;
    }
    if (g->drag != DRAG_NONE)
        return;
    /* where the press happened: the last cursor event before it, in the
     * event order. glfwGetCursorPos asks the X server where the pointer is
     * now, which on a busy GUI (seen under the sanitizers) is already the
     * drag's next position: a knob grabbed and moved at once was missed
     * and the selected surface dragged instead */
    if (!g->have_cursor)
        glfwGetCursorPos(win, &g->mx, &g->my);
    g->mx0 = g->mx;
    g->my0 = g->my;
    g->drag_button = button;
    if (button == GLFW_MOUSE_BUTTON_RIGHT || button == GLFW_MOUSE_BUTTON_MIDDLE) {
        g->drag = DRAG_PAN;
        return;
    }
    if (button != GLFW_MOUSE_BUTTON_LEFT)
        return;
    enum rtp_gui_widget w = rtp_gui_hit(&g->layout, g->gui_visible, (float)g->mx, (float)g->my);
    if (rtp_gui_slider_index(w) >= 0) {
        if (w == RTP_GUI_W_ISO) { /* a knob grabbed picks its surface */
            double lo, hi;
            iso_range(g, &lo, &hi);
            int k = rtp_gui_surfs_pick(&g->surfs, &g->layout.slider[0], lo, hi, (float)g->mx,
                                       4.0f * g->layout.scale);
            if (k >= 0)
                g->surfs.sel = (uint32_t)k;
        }
        g->drag = DRAG_SLIDER;
        g->drag_widget = w;
        apply_slider(g, w, (float)g->mx);
        return;
    }
    if (w == RTP_GUI_W_NAV) {
        update_nav(g);
        int a = rtp_gui_nav_hit(&g->nav, (float)g->mx, (float)g->my, 6.0f * g->layout.scale);
        if (a >= 0) {
            g->drag = DRAG_NAV;
            g->nav_axis = a;
            g->drag_origin0 = g->origin[a];
            return;
        }
    }
    g->drag = (mods & GLFW_MOD_SHIFT) ? DRAG_PAN : DRAG_ROTATE;
}

static void on_cursor(GLFWwindow *win, double x, double y)
{
    struct gui *g = glfwGetWindowUserPointer(win);
    float dx = (float)(x - g->mx), dy = (float)(y - g->my);
    g->mx = x;
    g->my = y;
    g->have_cursor = true;
    if (!g->inited)
        return;
    switch (g->drag) {
    case DRAG_ROTATE:
        rtp_gui_cam_rotate(&g->cam, dx, dy, g->win_h);
        g->dirty = true;
        break;
    case DRAG_PAN:
        rtp_gui_cam_pan(&g->cam, dx, dy, g->win_h);
        g->dirty = true;
        break;
    case DRAG_SLIDER:
        apply_slider(g, g->drag_widget, (float)x);
        break;
    case DRAG_NAV: {
        int a = g->nav_axis;
        uint32_t o =
            rtp_gui_nav_drag(&g->nav, a, (float)(x - g->mx0), (float)(y - g->my0), g->drag_origin0,
                             g->size[a], g->vi.sizes[a], g->vi.spacing[a]);
        if (o != g->origin[a]) {
            g->origin[a] = o;
            g->dirty = true;
        }
        break;
    }
    case DRAG_NONE:
        break;
    }
}

static void on_scroll(GLFWwindow *win, double xoff, double yoff)
{
    struct gui *g = glfwGetWindowUserPointer(win);
    (void)xoff;
    if (!g->inited || yoff == 0.0)
        return;
    rtp_gui_cam_zoom(&g->cam, (float)yoff, 0.02f * g->radius, 50.0f * g->radius);
    g->last_wheel_us = rtp_now_us();
    g->dirty = true;
}

static const uint8_t shade_cycle[] = {RTP_SHADE_PHONG,     RTP_SHADE_NORMALS,    RTP_SHADE_DEPTH,
                                      RTP_SHADE_CURV_MEAN, RTP_SHADE_CURV_GAUSS, RTP_SHADE_CURV_2D};

static void on_key(GLFWwindow *win, int key, int scancode, int action, int mods)
{
    struct gui *g = glfwGetWindowUserPointer(win);
    (void)scancode;
    if (g->inited && action != GLFW_RELEASE && (key == GLFW_KEY_LEFT || key == GLFW_KEY_RIGHT)) {
        /* fine isovalue steps: 1% of the range, 0.1% with shift */
        double lo, hi;
        iso_range(g, &lo, &hi);
        double step = (hi - lo) * ((mods & GLFW_MOD_SHIFT) ? 0.001 : 0.01);
        double iso = g->surfs.s[g->surfs.sel].iso + (key == GLFW_KEY_RIGHT ? step : -step);
        g->dirty |= rtp_gui_surfs_set_iso(&g->surfs, iso, lo, hi);
        return;
    }
    if (g->inited && action != GLFW_RELEASE && (key == GLFW_KEY_UP || key == GLFW_KEY_DOWN)) {
        /* opacity steps: 0.05, 0.01 with shift */
        double step = (mods & GLFW_MOD_SHIFT) ? 0.01 : 0.05;
        double op = g->surfs.s[g->surfs.sel].opacity + (key == GLFW_KEY_UP ? step : -step);
        g->dirty |= rtp_gui_surfs_set_opacity(&g->surfs, round(op * 100.0) / 100.0);
        return;
    }
    if (action != GLFW_PRESS)
        return;
    switch (key) {
    case GLFW_KEY_Q:
    case GLFW_KEY_ESCAPE:
        glfwSetWindowShouldClose(win, GLFW_TRUE);
        return;
    case GLFW_KEY_M:
        g->gui_visible = !g->gui_visible;
        return;
    case GLFW_KEY_H:
    case GLFW_KEY_F1:
        g->help_visible = !g->help_visible;
        return;
    case GLFW_KEY_S:
    case GLFW_KEY_F12:
        g->want_shot = true;
        return;
    default:
        break;
    }
    if (!g->inited)
        return;
    if (key == GLFW_KEY_C) {
        int n = (int)(sizeof shade_cycle), i = 0;
        while (i < n && shade_cycle[i] != g->shade)
            i++;
        i = (mods & GLFW_MOD_SHIFT) ? (i + n - 1) % n : (i + 1) % n;
        g->shade = shade_cycle[i % n];
        g->dirty = true;
    } else if (key == GLFW_KEY_LEFT_BRACKET || key == GLFW_KEY_RIGHT_BRACKET) {
        uint32_t n = g->nth + (key == GLFW_KEY_RIGHT_BRACKET ? 1u : 0u);
        n = key == GLFW_KEY_LEFT_BRACKET && n > 1 ? n - 1 : n;
        g->nth = n > RTP_HITS_MAX ? RTP_HITS_MAX : n;
        g->dirty = true;
    } else if (key == GLFW_KEY_T) {
        g->decomp = g->decomp == RTP_DECOMP_OBJECT ? RTP_DECOMP_SCREEN : RTP_DECOMP_OBJECT;
        g->dirty = true;
    } else if (key == GLFW_KEY_R) {
        reset_camera(g);
        g->dirty = true;
    } else if (key == GLFW_KEY_A || key == GLFW_KEY_INSERT) {
        double lo, hi;
        iso_range(g, &lo, &hi);
        if (rtp_gui_surfs_add(&g->surfs, lo, hi) >= 0)
            g->dirty = true;
        else
            set_error(g, "no surface added: at most " RTP_GUI_SURF_MAX_TEXT " are shown");
    } else if (key == GLFW_KEY_X || key == GLFW_KEY_DELETE) {
        g->dirty |= rtp_gui_surfs_remove(&g->surfs);
    } else if (key == GLFW_KEY_TAB) {
        rtp_gui_surfs_select(&g->surfs, (mods & GLFW_MOD_SHIFT) ? -1 : 1);
    } else if (key >= GLFW_KEY_1 && key < GLFW_KEY_1 + (int)g->surfs.n) {
        g->surfs.sel = (uint32_t)(key - GLFW_KEY_1);
    } else if (key == GLFW_KEY_P) {
        rtp_gui_surfs_color(&g->surfs, (mods & GLFW_MOD_SHIFT) ? -1 : 1);
        g->dirty = true;
    }
}

static void on_fb_size(GLFWwindow *win, int w, int h)
{
    struct gui *g = glfwGetWindowUserPointer(win);
    g->fb_w = w;
    g->fb_h = h;
    g->dirty = true;
}

/* ---- screenshot --------------------------------------------------------------- */

/* Reads the back buffer and writes DIR/rtp-viewer-NNNN.png atomically. */
static void screenshot(struct gui *g)
{
    size_t row = (size_t)g->fb_w * 3, need = row * (size_t)g->fb_h;
    struct rtp_diag diag = {{0}};
    if (need == 0)
        return;
    if (need > g->shot_cap) {
        uint8_t *b = realloc(g->shot_buf, need);
        if (!b) {
            set_error(g, "screenshot: out of memory");
            return;
        }
        g->shot_buf = b;
        g->shot_cap = need;
    }
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadBuffer(GL_BACK);
    glReadPixels(0, 0, g->fb_w, g->fb_h, GL_RGB, GL_UNSIGNED_BYTE, g->shot_buf);
    /* never overwrite an earlier run's screenshots */
    do
        snprintf(g->last_shot, sizeof g->last_shot, "%s/rtp-viewer-%04u.png", g->d.screenshot_dir,
                 g->shot_seq++);
    while (access(g->last_shot, F_OK) == 0 && g->shot_seq < 1000000u);
    /* GL rows run bottom-up: start at the last row, a negative stride */
    if (rtp_view_write_png(g->last_shot, g->shot_buf + need - row, (uint32_t)g->fb_w,
                           (uint32_t)g->fb_h, -(ptrdiff_t)row, &diag)) {
        char m[300];
        snprintf(m, sizeof m, "screenshot %s", diag.msg);
        set_error(g, m);
        return;
    }
    g->shots++;
    printf("rtp-viewer: screenshot %s\n", g->last_shot);
    fflush(stdout);
}

/* ---- the overlay --------------------------------------------------------------- */

static const uint8_t C_WHITE[4] = {255, 255, 255, 255};
static const uint8_t C_GREY[4] = {170, 170, 170, 255};
static const uint8_t C_TRACK[4] = {40, 40, 40, 200};
static const uint8_t C_FILL[4] = {90, 140, 200, 230};
static const uint8_t C_BLUE[4] = {60, 110, 255, 255};
static const uint8_t C_RED[4] = {255, 50, 40, 255};
static const uint8_t C_ORANGE[4] = {255, 160, 0, 255};
static const uint8_t C_AXIS[3][4] = {{255, 80, 80, 255}, {80, 230, 80, 255}, {255, 230, 60, 255}};

/* A surface's colour as a GUI colour. */
static void surf_color(const struct rtp_surface *sf, uint8_t alpha, uint8_t c[4])
{
    for (int i = 0; i < 3; i++)
        c[i] = (uint8_t)lroundf(fminf(fmaxf(sf->rgb[i], 0.0f), 1.0f) * 255.0f);
    c[3] = alpha;
}

/* The iso track: the histogram, then a knob per surface in its colour,
 * the selected one on top, taller and framed in white. */
static void draw_iso_knobs(struct gui *g, const struct rtp_gui_rect *t, double lo, double hi)
{
    float sc = g->layout.scale;
    const struct rtp_gui_surfs *ss = &g->surfs;
    for (uint32_t k = 0; k <= ss->n; k++) {
        uint32_t i = k < ss->n ? k : ss->sel;
        bool top = k == ss->n;
        if (!top && i == ss->sel)
            continue;
        uint8_t c[4];
        surf_color(&ss->s[i], 255, c);
        float kx = rtp_gui_slider_pos(t, lo, hi, ss->s[i].iso);
        float grow = top ? 3.0f * sc : 1.0f * sc;
        if (top)
            rect(g, kx - 3 * sc, t->y - grow - sc, 6 * sc, t->h + 2 * grow + 2 * sc, C_WHITE);
        rect(g, kx - 2 * sc, t->y - grow, 4 * sc, t->h + 2 * grow, c);
    }
}

static void draw_sliders(struct gui *g)
{
    char s[64];
    const struct rtp_surface *sel = &g->surfs.s[g->surfs.sel];
    float sc = g->layout.scale;
    for (int i = 0; i < RTP_GUI_NSLIDERS; i++) {
        const struct rtp_gui_rect *t = &g->layout.slider[i];
        enum rtp_gui_widget w = (enum rtp_gui_widget)(RTP_GUI_W_ISO + i);
        double lo, hi, v;
        uint8_t fill[4];
        memcpy(fill, C_FILL, sizeof fill);
        if (w == RTP_GUI_W_ISO) {
            iso_range(g, &lo, &hi);
            v = sel->iso;
            if (g->surfs.n > 1)
                snprintf(s, sizeof s, "iso %.4g (surface %u of %u)", (double)sel->iso,
                         g->surfs.sel + 1, g->surfs.n);
            else
                snprintf(s, sizeof s, "iso %.4g", (double)sel->iso);
        } else if (w == RTP_GUI_W_OPACITY) {
            lo = 0;
            hi = 1;
            v = sel->opacity;
            surf_color(sel, 230, fill);
            snprintf(s, sizeof s, "opacity %.2f", (double)sel->opacity);
        } else if (w == RTP_GUI_W_NTH) {
            lo = 1;
            hi = RTP_HITS_MAX;
            v = g->nth;
            snprintf(s, sizeof s, "intersection %u", g->nth);
        } else {
            int a = i - rtp_gui_slider_index(RTP_GUI_W_SIZE_X);
            lo = 1;
            hi = g->vi.sizes[a];
            v = g->size[a];
            snprintf(s, sizeof s, "%c size %u", "XYZ"[a], g -> size[a]);
        }
        float kx = rtp_gui_slider_pos(t, lo, hi, v);
        rect(g, t->x, t->y, t->w, t->h, C_TRACK);
        if (w == RTP_GUI_W_ISO && g->hist_ncols > 0) { /* where the data's values lie */
            static const uint8_t c_hist[4] = {200, 200, 200, 150};
            float cw = t->w / (float)g->hist_ncols;
            for (int k = 0; k < g->hist_ncols; k++) {
                float bh = (t->h + 6.0f * sc) * g->hist_cols[k];
                rect(g, t->x + cw * (float)k, t->y + t->h - bh, cw, bh, c_hist);
            }
        }
        if (w == RTP_GUI_W_ISO) {
            draw_iso_knobs(g, t, lo, hi);
        } else {
            rect(g, t->x, t->y, kx - t->x, t->h, fill);
            rect(g, kx - 2 * sc, t->y - 2 * sc, 4 * sc, t->h + 4 * sc, C_WHITE);
        }
        label(g, t->x + t->w + 6 * sc, t->y - sc, s, C_WHITE);
    }
}

static void draw_nav(struct gui *g)
{
    static const uint8_t bg[4] = {0, 0, 0, 110};
    const struct rtp_gui_rect *r = &g->layout.nav;
    struct rtp_gui_nav *n = &g->nav;
    float sc = g->layout.scale;
    update_nav(g);
    rect(g, r->x, r->y, r->w, r->h, bg);
    for (int k = 0; k < 8; k++)
        for (int i = 0; i < 3; i++)
            if (!(k & (1 << i))) {
                line(g, n->corner[k], n->corner[k | (1 << i)], sc, C_GREY);
                line(g, n->rcorner[k], n->rcorner[k | (1 << i)], 2.0f * sc, C_BLUE);
            }
    int hot = g->drag == DRAG_NAV ? g->nav_axis : g->hover_axis;
    for (int a = 0; a < 3; a++) {
        char s[2] = {"XYZ"[a], 0};
        line(g, n->axis0, n->axis1[a], (a == hot ? 4.0f : 2.0f) * sc, C_AXIS[a]);
        text(g, n->axis1[a][0] + 2 * sc, n->axis1[a][1] - 3 * sc, sc, s, C_AXIS[a]);
    }
}

static void draw_info(struct gui *g)
{
    char s[RTP_GUI_INFO_LINES][96];
    int n = 0;
    float sc = g->layout.scale;
    snprintf(s[n++], 96, "decomposition: %s space", rtp_decomp_name(g->decomp));
    snprintf(s[n++], 96, "entire volume: %u x %u x %u", g->vi.sizes[0], g->vi.sizes[1],
             g->vi.sizes[2]);
    snprintf(s[n++], 96, "displayed volume: %u x %u x %u at %u,%u,%u", g->size[0], g->size[1],
             g->size[2], g->origin[0], g->origin[1], g->origin[2]);
    snprintf(s[n++], 96, "FPS: %.1f (GUI %.0f), frame %.0f ms", (double)g->fps_render,
             (double)g->fps_redraw, (double)median_latency(g, false));
    uint32_t out[8];
    uint32_t nout = g->ready ? rtp_driver_out(g->drv, out, 8) : 0;
    int k = snprintf(s[n], 96, "raycasters: %u", g->o->drv.nraycasters);
    for (uint32_t i = 0; i < nout && i < 8 && k > 0 && k < 80; i++)
        k += snprintf(s[n] + k, 96 - (size_t)k, "%s%u", i ? "," : ", out: rank ", out[i]);
    if (nout > 8 && k > 0 && k < 90)
        snprintf(s[n] + k, 96 - (size_t)k, ",...");
    n++;
    snprintf(s[n++], 96, "bits per voxel: %u original, %u displayed", g->vi.orig_bits,
             g->vi.served_bits);
    snprintf(s[n++], 96, "shading: %s  (h: help)", rtp_shade_name(g->shade));
    int first_surf = n;
    for (uint32_t i = 0; i < g->surfs.n; i++) {
        const struct rtp_surface *sf = &g->surfs.s[i];
        char hex[7];
        rtp_gui_surf_hex(sf->rgb, hex);
        snprintf(s[n++], 96, "%s%u: iso %.4g, opacity %.2f, #%s", i == g->surfs.sel ? "> " : "",
                 i + 1, (double)sf->iso, (double)sf->opacity, hex);
    }
    /* bottom-aligned: more surfaces grow the block upwards */
    float y = g->layout.info.y + g->layout.info.h - 10.0f * (float)n * sc;
    for (int i = 0; i < n; i++, y += 10.0f * sc) {
        label(g, g->layout.info.x + (i >= first_surf ? 8.0f * sc : 0.0f), y, s[i], C_WHITE);
        if (i >= first_surf) { /* a swatch of the surface's colour */
            uint8_t c[4];
            surf_color(&g->surfs.s[i - first_surf], 255, c);
            rect(g, g->layout.info.x - 2 * sc, y, 7 * sc, 7 * sc, c);
        }
    }
}

/* Key column, then what it does (stb_easy_font is proportional: two
 * columns drawn apart). */
static const char *help_lines[][2] = {
    {"rtp-viewer keys and mouse", ""},
    {"", ""},
    {"left drag", "rotate about the region centre"},
    {"right/middle drag", "pan (also shift + left drag)"},
    {"wheel", "zoom"},
    {"sliders (top left)", "isovalue, opacity, X/Y/Z region size, intersection"},
    {"iso slider", "a knob per surface: grab one to select and move it"},
    {"navigator axes", "drag to move the region"},
    {"left / right", "isovalue -/+ 1% of the range (shift: 0.1%)"},
    {"up / down", "opacity +/- 0.05 (shift: 0.01)"},
    {"a, Insert", "add a surface (up to " RTP_GUI_SURF_MAX_TEXT ")"},
    {"x, Delete", "remove the selected surface"},
    {"Tab / shift+Tab, 1-4", "select the next / previous / n-th surface"},
    {"p / shift+p", "next / previous palette colour"},
    {"[ / ]", "previous / next intersection"},
    {"m", "hide / show sliders, navigator, information"},
    {"c / shift+c", "next / previous shading mode"},
    {"t", "screen / object space decomposition"},
    {"s, F12", "screenshot (PNG)"},
    {"r", "reset the view"},
    {"h, F1", "this help"},
    {"q, Esc", "quit"},
};

static void draw_help(struct gui *g)
{
    static const uint8_t bg[4] = {0, 0, 0, 200};
    int n = (int)(sizeof help_lines / sizeof help_lines[0]);
    float sc = g->layout.scale;
    float kw = 0.0f, dw = 0.0f, h = (10.0f * (float)n + 12.0f) * sc;
    for (int i = 2; i < n; i++) {
        kw = fmaxf(kw, text_width(g, help_lines[i][0]));
        dw = fmaxf(dw, text_width(g, help_lines[i][1]));
    }
    float w = fmaxf(kw + 12.0f * sc + dw, text_width(g, help_lines[0][0])) + 16.0f * sc;
    float x = 0.5f * ((float)g->win_w - w), y = 0.5f * ((float)g->win_h - h);
    rect(g, x, y, w, h, bg);
    frame_rect(g, x, y, w, h, 1.0f, C_GREY);
    for (int i = 0; i < n; i++) {
        float ty = y + (6 + 10.0f * (float)i) * sc;
        text(g, x + 8 * sc, ty, sc, help_lines[i][0], i == 0 ? C_ORANGE : C_WHITE);
        text(g, x + (8 + 12.0f) * sc + kw, ty, sc, help_lines[i][1], C_WHITE);
    }
}

static bool disconnected(const struct gui *g, uint64_t now)
{
    uint64_t last = g->last_frame_us > g->last_alive_us ? g->last_frame_us : g->last_alive_us;
    return g->ready && now - last > DISCONNECT_US;
}

static void draw_marks(struct gui *g, uint64_t now)
{
    float W = (float)g->win_w, H = (float)g->win_h, sc = g->layout.scale;
    char s[160];
    if (!g->ready) {
        char miss[128];
        rtp_driver_missing(g->drv, miss, sizeof miss);
        snprintf(s, sizeof s, "waiting for %s", miss[0] ? miss : "the pipeline");
        label(g, 0.5f * (W - text_width(g, s)), 0.5f * H, s, C_ORANGE);
    }
    if (disconnected(g, now)) {
        frame_rect(g, 0, 0, W, H, 4.0f * sc, C_RED);
        snprintf(s, sizeof s, "DISCONNECTED: no frame or heartbeat for %.1f s",
                 (double)(now - (g->last_frame_us > g->last_alive_us ? g->last_frame_us
                                                                     : g->last_alive_us)) *
                     1e-6);
        label(g, 0.5f * (W - text_width(g, s)), 0.5f * H - 20.0f * sc, s, C_RED);
    } else if (g->have_frame && (g->shown_flags & RTP_FRAME_DEGRADED)) {
        int k = snprintf(s, sizeof s, "DEGRADED: missing rank");
        for (uint32_t i = 0; i < g->shown_nmissing && i < 8 && k < 140; i++)
            k += snprintf(s + k, sizeof s - (size_t)k, " %u", g->shown_missing[i]);
        frame_rect(g, 0, 0, W, H, 3.0f * sc, C_ORANGE);
        label(g, W - text_width(g, s) - 8 * sc, H - 14 * sc, s, C_ORANGE);
    }
    if (g->have_frame && g->shown_lowres && !disconnected(g, now))
        label(g, W - text_width(g, "preview") - 8 * sc, H - 26 * sc, "preview", C_GREY);
    if (g->errmsg[0] && now - g->errmsg_us < 5000000u) {
        float y = g->layout.info.y - 14.0f * sc;
        label(g, 8 * sc, y > 0 ? y : 0, g->errmsg, C_RED);
    }
}

static void draw(struct gui *g, uint64_t now)
{
    glfwGetWindowSize(g->win, &g->win_w, &g->win_h);
    rtp_gui_layout_compute(&g->layout, g->win_w, g->win_h);
    g->nverts = 0;
    if (g->have_frame) {
        static const uint8_t c0[4] = {255, 255, 255, 255};
        struct rtp_gui_rect b = rtp_gui_letterbox(g->tex_w, g->tex_h, g->win_w, g->win_h);
        push(g, b.x, b.y, 0, 0, c0);
        push(g, b.x + b.w, b.y, 1, 0, c0);
        push(g, b.x + b.w, b.y + b.h, 1, 1, c0);
        push(g, b.x, b.y, 0, 0, c0);
        push(g, b.x + b.w, b.y + b.h, 1, 1, c0);
        push(g, b.x, b.y + b.h, 0, 1, c0);
    }
    int ntex = g->nverts;
    if (g->inited && g->gui_visible) {
        if (g->drag == DRAG_NONE) {
            update_nav(g);
            g->hover_axis =
                rtp_gui_nav_hit(&g->nav, (float)g->mx, (float)g->my, 6.0f * g->layout.scale);
        }
        draw_sliders(g);
        draw_nav(g);
        draw_info(g);
    }
    draw_marks(g, now);
    if (g->help_visible)
        draw_help(g);

    glViewport(0, 0, g->fb_w, g->fb_h);
    glClearColor(0.08f, 0.08f, 0.1f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    glUseProgram(g->prog);
    glUniform2f(g->u_win, (float)(g->win_w > 0 ? g->win_w : 1),
                (float)(g->win_h > 0 ? g->win_h : 1));
    glBindVertexArray(g->vao);
    glBindBuffer(GL_ARRAY_BUFFER, g->vbo);
    glBufferSubData(GL_ARRAY_BUFFER, 0, (GLsizeiptr)((size_t)g->nverts * sizeof(struct vtx)),
                    g->verts);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, g->tex);
    if (ntex) {
        glDisable(GL_BLEND);
        glUniform1i(g->u_use_tex, 1);
        glDrawArrays(GL_TRIANGLES, 0, ntex);
    }
    if (g->nverts > ntex) {
        glEnable(GL_BLEND);
        glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
        glUniform1i(g->u_use_tex, 0);
        glDrawArrays(GL_TRIANGLES, ntex, g->nverts - ntex);
    }
    if (g->want_shot) {
        g->want_shot = false;
        screenshot(g);
    }
    glfwSwapBuffers(g->win);
    g->redraws++;
}

/* ---- stats -------------------------------------------------------------------- */

static void write_stats(struct gui *g, uint64_t now)
{
    char tmp[600];
    FILE *f;
    if (!g->d.stats_file)
        return;
    snprintf(tmp, sizeof tmp, "%s.tmp", g->d.stats_file);
    f = fopen(tmp, "w");
    if (!f)
        return;
    fprintf(f, "elapsed_s %.3f\nredraws %llu\nredraw_fps %.1f\nrender_fps %.2f\n", now_s(g),
            (unsigned long long)g->redraws, (double)g->fps_redraw, (double)g->fps_render);
    fprintf(f, "ready %d\nframes_shown %llu\nreqs_sent %llu\nin_flight %u\n", g->ready,
            (unsigned long long)g->frames_shown, (unsigned long long)g->reqs_sent,
            g->ready ? rtp_driver_in_flight(g->drv) : 0);
    fprintf(f, "frame_id %llu\nframe_w %u\nframe_h %u\nframe_lowres %d\n",
            (unsigned long long)g->shown_id, g->tex_w, g->tex_h, g->shown_lowres);
    fprintf(f, "degraded_retries %llu\n", (unsigned long long)g->degraded_retries);
    fprintf(f, "degraded %d\nconnected %d\n",
            g->have_frame && (g->shown_flags & RTP_FRAME_DEGRADED), !disconnected(g, now));
    fprintf(f, "ranks_out %u\n", g->ready ? rtp_driver_out(g->drv, NULL, 0) : 0);
    fprintf(f, "win_w %d\nwin_h %d\nfb_w %d\nfb_h %d\n", g->win_w, g->win_h, g->fb_w, g->fb_h);
    fprintf(f, "gui_visible %d\nhelp_visible %d\nscreenshots %u\nlast_shot %s\n", g->gui_visible,
            g->help_visible, g->shots, g->last_shot[0] ? g->last_shot : "-");
    if (g->inited) {
        static const char *names[RTP_GUI_NSLIDERS] = {"iso",    "opacity", "size_x",
                                                      "size_y", "size_z",  "nth"};
        const struct rtp_gui_surfs *ss = &g->surfs;
        fprintf(f, "iso %.5f\nopacity %.4f\nnsurf %u\nsurf_sel %u\n", (double)ss->s[ss->sel].iso,
                (double)ss->s[ss->sel].opacity, ss->n, ss->sel);
        for (uint32_t i = 0; i < ss->n; i++) {
            char hex[7];
            rtp_gui_surf_hex(ss->s[i].rgb, hex);
            fprintf(f, "surf_%u %.5f %.4f %s\n", i, (double)ss->s[i].iso, (double)ss->s[i].opacity,
                    hex);
        }
        fprintf(f, "nth %u\nshade %s\ndecomp %s\n", g->nth, rtp_shade_name(g->shade),
                rtp_decomp_name(g->decomp));
        fprintf(f, "origin %u %u %u\nsize %u %u %u\nvolume %u %u %u\n", g->origin[0], g->origin[1],
                g->origin[2], g->size[0], g->size[1], g->size[2], g->vi.sizes[0], g->vi.sizes[1],
                g->vi.sizes[2]);
        fprintf(f, "range %.5f %.5f\n", g->vi.range[0], g->vi.range[1]);
        for (int i = 0; i < RTP_GUI_NSLIDERS; i++) {
            const struct rtp_gui_rect *t = &g->layout.slider[i];
            fprintf(f, "slider_%s %.1f %.1f %.1f %.1f\n", names[i], (double)t->x, (double)t->y,
                    (double)t->w, (double)t->h);
        }
        const struct rtp_gui_rect *ir = &g->layout.info;
        fprintf(f, "info %.1f %.1f %.1f %.1f\n", (double)ir->x, (double)ir->y, (double)ir->w,
                (double)ir->h);
        const struct rtp_gui_rect *nr = &g->layout.nav;
        fprintf(f, "nav %.1f %.1f %.1f %.1f\n", (double)nr->x, (double)nr->y, (double)nr->w,
                (double)nr->h);
        update_nav(g);
        for (int a = 0; a < 3; a++)
            fprintf(f, "nav_axis_%c %.2f %.2f %.2f %.2f %.4f\n", "xyz"[a],
                    (double)g -> nav.axis0[0], (double)g->nav.axis0[1], (double)g->nav.axis1[a][0],
                    (double)g->nav.axis1[a][1], (double)g->nav.axis_world[a]);
        fprintf(f, "latency_full_ms %.1f\nlatency_preview_ms %.1f\n",
                (double)median_latency(g, false), (double)median_latency(g, true));
        fprintf(f, "cam_dist %.5f\ncam_yaw %.5f\ncam_pitch %.5f\n", (double)g->cam.dist,
                (double)g->cam.yaw, (double)g->cam.pitch);
    }
    if (fclose(f) == 0)
        rename(tmp, g->d.stats_file);
    else
        unlink(tmp);
}

static void update_rates(struct gui *g, uint64_t now)
{
    uint64_t dt = now - g->rate_t0_us;
    if (dt < 1000000u)
        return;
    g->fps_redraw = (float)((double)(g->redraws - g->rate_redraws0) * 1e6 / (double)dt);
    g->fps_render = (float)((double)(g->frames_shown - g->rate_frames0) * 1e6 / (double)dt);
    g->rate_t0_us = now;
    g->rate_redraws0 = g->redraws;
    g->rate_frames0 = g->frames_shown;
}

static bool any_alive(const struct gui *g)
{
    if (rtp_driver_peer_alive(g->drv, RTP_ROLE_COMPOSITOR, 0))
        return true;
    for (uint32_t r = 0; r < g->o->drv.nraycasters; r++)
        if (rtp_driver_peer_alive(g->drv, RTP_ROLE_RAYCASTER, r))
            return true;
    return false;
}

/* ---- run ---------------------------------------------------------------------- */

static void on_glfw_error(int code, const char *msg)
{
    fprintf(stderr, "rtp-viewer: GLFW error %d: %s\n", code, msg);
}

/* The desc with its defaults filled in, once (sokol's _sg_def). */
static struct rtp_gui_desc gui_def(const struct rtp_gui_desc *desc)
{
    struct rtp_gui_desc d = *desc;
    struct rtp_view_opts *o = &d.view;
    if (!o->drv.nraycasters)
        o->drv.nraycasters = 1;
    if (!o->drv.max_in_flight)
        o->drv.max_in_flight = RTP_GUI_IN_FLIGHT;
    o->timeout_ms = rtp_view_opts_timeout_ms(o);
    if (!o->view.width || !o->view.height) {
        o->view.width = RTP_VIEW_SIZE;
        o->view.height = RTP_VIEW_SIZE;
    }
    if (!d.lowres_div)
        d.lowres_div = RTP_GUI_LOWRES_DIV;
    if (!(d.max_fps > 0.0f))
        d.max_fps = RTP_GUI_MAX_FPS;
    if (!d.screenshot_dir)
        d.screenshot_dir = ".";
    return d;
}

/* GLFW window, GL 3.3 core context, GLEW, our GL objects and callbacks.
 * On failure returns RTP_EGL with diag set and leaves g->win for the
 * caller to destroy (NULL when none opened). */
static int open_window(struct gui *g, struct rtp_diag *diag)
{
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_DOUBLEBUFFER, GLFW_TRUE);
    const struct rtp_view *v = &g->o->view;
    g->win = glfwCreateWindow((int)v->width, (int)v->height, "rtp-viewer", NULL, NULL);
    if (!g->win)
        return rtp_diag_set(diag, RTP_EGL,
                            "cannot open a %ux%u window with an OpenGL 3.3 core context", v->width,
                            v->height);
    glfwMakeContextCurrent(g->win);
    glewExperimental = GL_TRUE;
    GLenum ge = glewInit();
    if (ge != GLEW_OK)
        return rtp_diag_set(diag, RTP_EGL, "GLEW: %s", (const char *)glewGetErrorString(ge));
    while (glGetError() != GL_NO_ERROR)
        ; /* glewInit leaves GL_INVALID_ENUM on core contexts */
    if (gl_setup(g, diag) != 0)
        return RTP_EGL;
    glfwSwapInterval(0); /* we pace redraws ourselves */
    glfwSetWindowUserPointer(g->win, g);
    glfwSetMouseButtonCallback(g->win, on_button);
    glfwSetCursorPosCallback(g->win, on_cursor);
    glfwSetScrollCallback(g->win, on_scroll);
    glfwSetKeyCallback(g->win, on_key);
    glfwSetFramebufferSizeCallback(g->win, on_fb_size);
    glfwGetFramebufferSize(g->win, &g->fb_w, &g->fb_h);
    glfwGetWindowSize(g->win, &g->win_w, &g->win_h);
    return 0;
}

/* Redraws at max_fps until the window closes, a signal, quit_after_s, or
 * the handshake limit passes (RTP_ETIMEOUT, diag naming who is missing). */
static int run_loop(struct gui *g, struct rtp_diag *diag)
{
    double period = 1.0 / (double)g->d.max_fps;
    double next = now_s(g);
    uint32_t timeout_ms = g->o->timeout_ms;
    g->rate_t0_us = rtp_now_us();
    while (!glfwWindowShouldClose(g->win) && !rtp_net_stop) {
        /* input wakes us early: handle it, redraw only on the beat */
        for (;;) {
            double wait = next - now_s(g);
            if (wait <= 0.0 || glfwWindowShouldClose(g->win) || rtp_net_stop)
                break;
            glfwWaitEventsTimeout(wait);
        }
        glfwPollEvents();
        next += period;
        if (next < now_s(g))
            next = now_s(g);

        uint64_t now = rtp_now_us();
        struct rtp_diag pd = {{0}};
        if (rtp_driver_poll(g->drv, 0, &pd) < 0)
            set_error(g, pd.msg);
        if (!g->ready && rtp_driver_state(g->drv) == RTP_DRIVER_READY) {
            g->ready = true;
            g->last_alive_us = now;
            init_state(g);
        }
        if (!g->ready && now - g->t_start_us > (uint64_t)timeout_ms * 1000u) {
            char miss[200];
            rtp_driver_missing(g->drv, miss, sizeof miss);
            return rtp_diag_set(diag, RTP_ETIMEOUT, "pipeline not ready after %u ms: missing %s",
                                timeout_ms, miss[0] ? miss : "VOLUME_INFO");
        }
        if (g->ready) {
            if (any_alive(g))
                g->last_alive_us = now;
            take_frame(g, now);
            maybe_submit(g, now);
        }
        draw(g, now);
        update_rates(g, rtp_now_us());
        if (now >= g->stats_due_us) {
            write_stats(g, now);
            g->stats_due_us = now + 250000u;
        }
        if (g->d.quit_after_s > 0.0 && now_s(g) > g->d.quit_after_s)
            break;
    }
    return 0;
}

int rtp_gui_run(const struct rtp_gui_desc *desc, struct rtp_diag *diag)
{
    struct gui *g;
    int rc = 0;

    assert(desc && diag);
    g = calloc(1, sizeof *g);
    if (!g)
        return rtp_diag_set(diag, RTP_ENOMEM, "out of memory");
    g->d = gui_def(desc);
    g->o = &g->d.view;
    g->gui_visible = true;
    g->hover_axis = -1;
    g->t_start_us = rtp_now_us();

    if (g->d.trace_file) {
        g->trace = fopen(g->d.trace_file, "a");
        if (!g->trace) {
            rc = rtp_diag_set(diag, RTP_EIO, "--trace-file %s: %s", g->d.trace_file,
                              strerror(errno));
            goto out_free;
        }
    }
    g->drv = rtp_driver_create(&g->o->drv, diag);
    if (!g->drv) {
        rc = RTP_EPEER;
        goto out_trace;
    }
    glfwSetErrorCallback(on_glfw_error);
    if (!glfwInit()) {
        rc = rtp_diag_set(diag, RTP_EGL, "cannot initialise GLFW (is DISPLAY set?)");
        goto out_driver;
    }
    rc = open_window(g, diag);
    if (rc)
        goto out_gl;
    rtp_net_install_signals();
    rtp_net_heap_keep(); /* each FRAME reuses the last one's pages */
    rc = run_loop(g, diag);
    write_stats(g, rtp_now_us());

out_gl:
    gl_teardown(g);
    if (g->win)
        glfwDestroyWindow(g->win);
    glfwTerminate();
out_driver:
    rtp_driver_destroy(&g->drv);
out_trace:
    if (g->trace)
        fclose(g->trace);
out_free:
    free(g->shot_buf);
    free(g);
    return rc;
}
