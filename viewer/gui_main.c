/* viewer/gui_main: rtp-viewer's command line: parses the flags into a
 * struct rtp_gui_desc and runs the GUI (viewer/gui_app.c). */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto/proto.h"
#include "viewer/gui.h"

static void usage(FILE *f)
{
    fputs("usage: rtp-viewer --pub EP --frame-ep EP --ctl EP --loader EP [options]\n"
          "The rtpara GUI: a window showing the newest frame, with the seed's\n"
          "sliders, navigator and information; drives the pipeline's frames.\n"
          "\n"
          "endpoints (the viewer binds the first three, connects to the loader):\n"
          "  --pub EP               PUB for FRAME_REQs (raycasters, compositor)\n"
          "  --frame-ep EP          PULL for FRAMEs from the compositor\n"
          "                         (also --frames-ep, --frames EP)\n"
          "  --ctl EP               PULL for HELLO/HEARTBEAT/BYE/ERROR\n"
          "  --loader EP            the loader's REP (VOLUME_INFO)\n"
          "render state:\n"
          "  -r, --raycasters N     raycaster ranks 0..N-1 (default 1)\n"
          "  -t, --decomp MODE      screen|object (default screen; key t)\n"
          "  -w, --size WxH         window size (default 512x512)\n"
          "  --iso VALUE            isovalue, data units (default: the driver's\n"
          "                         choice from the histogram)\n"
          "  --nth N                n-th intersection, 1..8 (default 1)\n"
          "  --shade MODE           phong|normals|depth|curv-mean|curv-gauss|\n"
          "                         curv-2d (default phong; key c)\n"
          "  --filter F             cubic|trilinear (default cubic)\n"
          "  --step S               march step, voxels (default 0.5)\n"
          "  --fov DEG              vertical field of view (default 45, as rtp-snap)\n"
          "  -s, --region-size XxYxZ  displayed region (default: the loader's\n"
          "                         expected sizes)\n"
          "  --region-origin X,Y,Z  (default: centred in the volume)\n"
          "  --region X,Y,Z,W,H,D   origin and size together (as rtp-snap)\n"
          "  --eye X,Y,Z            first eye position, world units (default:\n"
          "                         the driver's view framing the region)\n"
          "  --center X,Y,Z         orbit centre (default: the region's centre)\n"
          "  --deadline-ms MS       fixed compositor deadline (default: 4x the\n"
          "                         median latency, 0.5..10 s)\n"
          "pacing:\n"
          "  --no-lowres            no preview frames while dragging\n"
          "  --lowres-div N         preview = window size / N (default 4)\n"
          "  --max-in-flight N      frames requested, not yet shown (default 2;\n"
          "                         also --in-flight)\n"
          "  --max-fps F            redraw rate cap (default 60)\n"
          "  --timeout-ms MS        give up when the pipeline is not ready\n"
          "                         after MS (default 20000)\n"
          "files:\n"
          "  --screenshot-dir DIR   where s/F12 writes rtp-viewer-NNNN.png (.)\n"
          "  --trace-file PATH      append one text line per FRAME_REQ sent\n"
          "  --stats-file PATH      rewrite counters and widget layout 4x/s\n"
          "  --quit-after S         exit after S seconds (tests)\n"
          "  -v, --verbose          the driver's handshake lines on stderr\n"
          "  -h, --help             this text\n"
          "keys: h/F1 help, m hide GUI, c shading, t decomposition, s/F12\n"
          "screenshot, r reset view, q/Esc quit; drag rotates, right/middle or\n"
          "shift drag pans, wheel zooms.\n",
          f);
}

static int bad(const char *flag, const char *val, const char *why)
{
    fprintf(stderr, "rtp-viewer: %s '%s': %s (see --help)\n", flag, val ? val : "", why);
    return 2;
}

static bool parse_f(const char *s, float lo, float hi, float *out)
{
    char *end;
    errno = 0;
    float v = strtof(s, &end);
    if (errno || end == s || *end || !(v >= lo && v <= hi))
        return false;
    *out = v;
    return true;
}

int main(int argc, char **argv)
{
    struct rtp_gui_desc d;
    memset(&d, 0, sizeof d);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            usage(stdout);
            return 0;
        }
        if (!strcmp(a, "-v") || !strcmp(a, "--verbose")) {
            d.verbose = 1;
            continue;
        }
        if (!strcmp(a, "--no-lowres")) {
            d.no_lowres = true;
            continue;
        }
        if (a[0] != '-')
            return bad("argument", a, "unexpected");
        if (i + 1 >= argc)
            return bad(a, "", "needs a value");
        const char *v = argv[++i];
        uint32_t dims[3];
        if (!strcmp(a, "--pub"))
            d.pub = v;
        else if (!strcmp(a, "--frame-ep") || !strcmp(a, "--frames-ep") || !strcmp(a, "--frames")) {
            if (!strstr(v, "://"))
                return bad(a, v, "not an endpoint (ipc://... or tcp://...)");
            d.frames_ep = v;
        } else if (!strcmp(a, "--ctl"))
            d.ctl = v;
        else if (!strcmp(a, "--loader"))
            d.loader = v;
        else if (!strcmp(a, "-r") || !strcmp(a, "--raycasters")) {
            if (rtp_parse_u32(v, 1, RTP_ASSIGN_MAX, &d.raycasters))
                return bad(a, v, "not a count in 1..256");
        } else if (!strcmp(a, "-t") || !strcmp(a, "--decomp")) {
            d.decomp = (uint8_t)rtp_decomp_parse(v);
            if (!d.decomp)
                return bad(a, v, "not screen or object");
        } else if (!strcmp(a, "-w") || !strcmp(a, "--size")) {
            uint32_t wh[2];
            if (rtp_parse_dims2(v, wh) != 0 || wh[0] > RTP_IMAGE_DIM_MAX ||
                wh[1] > RTP_IMAGE_DIM_MAX)
                return bad(a, v, "not WxH within 1..8192");
            d.width = wh[0];
            d.height = wh[1];
        } else if (!strcmp(a, "--iso")) {
            if (!parse_f(v, -3.4e38f, 3.4e38f, &d.iso))
                return bad(a, v, "not a finite number");
            d.iso_set = true;
        } else if (!strcmp(a, "--nth")) {
            if (rtp_parse_u32(v, 1, RTP_HITS_MAX, &d.nth))
                return bad(a, v, "not in 1..8");
        } else if (!strcmp(a, "--shade")) {
            d.shade = (uint8_t)rtp_shade_parse(v);
            if (!d.shade)
                return bad(a, v, "unknown shading mode");
        } else if (!strcmp(a, "--filter")) {
            d.filter = (uint8_t)rtp_filter_parse(v);
            if (!d.filter)
                return bad(a, v, "not cubic or trilinear");
        } else if (!strcmp(a, "--step")) {
            if (!parse_f(v, 1e-3f, 8.0f, &d.step))
                return bad(a, v, "not in (0, 8] voxels");
        } else if (!strcmp(a, "--fov")) {
            if (!parse_f(v, 1.0f, 170.0f, &d.fov_deg))
                return bad(a, v, "not in 1..170 degrees");
        } else if (!strcmp(a, "-s") || !strcmp(a, "--region-size")) {
            if (rtp_parse_dims3(v, dims) != 0)
                return bad(a, v, "not XxYxZ");
            memcpy(d.region_size, dims, sizeof dims);
            d.region_size_set = true;
        } else if (!strcmp(a, "--region-origin")) {
            float o[3];
            if (rtp_parse_vec3(v, o) != 0 || o[0] < 0 || o[1] < 0 || o[2] < 0)
                return bad(a, v, "not X,Y,Z voxels >= 0");
            for (int k = 0; k < 3; k++)
                d.region_origin[k] = (uint32_t)o[k];
            d.region_origin_set = true;
        } else if (!strcmp(a, "--region")) {
            unsigned r[6];
            int n = 0;
            if (sscanf(v, "%u,%u,%u,%u,%u,%u%n", &r[0], &r[1], &r[2], &r[3], &r[4], &r[5], &n) !=
                    6 ||
                v[n] || strchr(v, '-') || !r[3] || !r[4] || !r[5])
                return bad(a, v, "not X,Y,Z,W,H,D (origin and size in voxels)");
            for (int k = 0; k < 3; k++) {
                d.region_origin[k] = r[k];
                d.region_size[k] = r[3 + k];
            }
            d.region_origin_set = d.region_size_set = true;
        } else if (!strcmp(a, "--eye") || !strcmp(a, "--center")) {
            bool eye = !strcmp(a, "--eye");
            if (rtp_parse_vec3(v, eye ? d.eye : d.center) != 0)
                return bad(a, v, "not X,Y,Z (finite, world units)");
            if (eye)
                d.eye_set = true;
            else
                d.center_set = true;
        } else if (!strcmp(a, "--deadline-ms")) {
            if (rtp_parse_u32(v, 1, 600000, &d.deadline_ms))
                return bad(a, v, "not in 1..600000");
        } else if (!strcmp(a, "--timeout-ms")) {
            if (rtp_parse_u32(v, 1, 3600000, &d.timeout_ms))
                return bad(a, v, "not in 1..3600000");
        } else if (!strcmp(a, "--lowres-div")) {
            if (rtp_parse_u32(v, 1, 64, &d.lowres_div))
                return bad(a, v, "not in 1..64");
        } else if (!strcmp(a, "--max-in-flight") || !strcmp(a, "--in-flight")) {
            if (rtp_parse_u32(v, 1, 16, &d.max_inflight))
                return bad(a, v, "not in 1..16");
        } else if (!strcmp(a, "--max-fps")) {
            if (!parse_f(v, 1.0f, 1000.0f, &d.max_fps))
                return bad(a, v, "not in 1..1000");
        } else if (!strcmp(a, "--quit-after")) {
            float q;
            if (!parse_f(v, 0.01f, 1e6f, &q))
                return bad(a, v, "not a positive number of seconds");
            d.quit_after_s = q;
        } else if (!strcmp(a, "--screenshot-dir"))
            d.screenshot_dir = v;
        else if (!strcmp(a, "--trace-file"))
            d.trace_file = v;
        else if (!strcmp(a, "--stats-file"))
            d.stats_file = v;
        else
            return bad("option", a, "unknown");
    }
    if (!d.pub || !d.frames_ep || !d.ctl || !d.loader) {
        fprintf(stderr, "rtp-viewer: --pub, --frame-ep, --ctl and --loader "
                        "are required (see --help)\n");
        return 2;
    }
    return rtp_gui_run(&d) == 0 ? 0 : 1;
}
