/* test-viewer-opts: the flags rtp-snap and rtp-viewer share (viewer/opts.c):
 * each range's ends accepted and the values past them refused naming the
 * flag and the value; aliases and "--flag=value"; defaults; the programs'
 * own flags; and both binaries, where built beside this one, giving the
 * same message for the same bad shared flag. Also the one median. */
#include <libgen.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "tests/tap.h"
#include "viewer/view.h"

/* Parses "prog ARGS..." (whitespace separated) with no own flags. */
static int parse(struct rtp_view_opts *o, const char *args, struct rtp_diag *d)
{
    static char buf[1024];
    char *argv[64];
    int argc = 0;
    snprintf(buf, sizeof buf, "%s", args);
    argv[argc++] = "prog";
    for (char *t = strtok(buf, " "); t && argc < 63; t = strtok(NULL, " "))
        argv[argc++] = t;
    argv[argc] = NULL;
    memset(o, 0, sizeof *o);
    memset(d, 0, sizeof *d);
    return rtp_view_opts_parse(o, argc, argv, NULL, 0, NULL, NULL, d);
}

/* flag with value is refused, the message naming both and want. */
static void refused(const char *flag, const char *val, const char *want)
{
    struct rtp_view_opts o;
    struct rtp_diag d;
    char args[256], named[256];
    snprintf(args, sizeof args, "%s %s", flag, val);
    snprintf(named, sizeof named, "%s '%s'", flag, val);
    int rc = parse(&o, args, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, named) && strstr(d.msg, want), "%s %s refused: %s",
           flag, val, d.msg);
}

static void accepted(const char *args)
{
    struct rtp_view_opts o;
    struct rtp_diag d;
    int rc = parse(&o, args, &d);
    tap_ok(rc == 0, "%s accepted%s%s", args, rc ? ": " : "", d.msg);
}

static void ranges(void)
{
    static const struct {
        const char *flag, *lo, *hi, *below, *above, *want;
    } r[] = {
        {"--raycasters", "1", "256", "0", "257", "1..256"},
        {"-r", "1", "256", "0", "257", "1..256"},
        {"--nth", "1", "8", "0", "9", "1..8"},
        {"--size", "1x1", "8192x8192", "0x4", "8193x4", "WxH, each 1..8192"},
        {"--fov", "0.001", "179.9", "0", "180", "(0, 180)"},
        {"--step", "0.001", "8", "0", "8.01", "(0, 8]"},
        {"--deadline-ms", "1", "600000", "0", "600001", "1..600000"},
        {"--timeout-ms", "1", "3600000", "0", "3600001", "1..3600000"},
        {"--in-flight", "1", "16", "0", "17", "1..16"},
        {"--max-in-flight", "1", "16", "0", "17", "1..16"},
    };
    for (size_t i = 0; i < sizeof r / sizeof r[0]; i++) {
        char a[128];
        snprintf(a, sizeof a, "%s %s", r[i].flag, r[i].lo);
        accepted(a);
        snprintf(a, sizeof a, "%s %s", r[i].flag, r[i].hi);
        accepted(a);
        refused(r[i].flag, r[i].below, r[i].want);
        refused(r[i].flag, r[i].above, r[i].want);
    }
    refused("--fov", "nan", "(0, 180)");
    refused("--iso", "nan", "finite");
    refused("--iso", "1e39", "finite");
    refused("--decomp", "tiles", "screen|object");
    refused("--shade", "toon", "phong|");
    refused("--filter", "nearest", "cubic|trilinear");
    refused("--region", "-1,0,0,8,8,8", "X,Y,Z,W,H,D");
    refused("--region", "0,0,0,8,0,8", "sizes > 0");
    refused("--region", "0,0,0,8,8", "X,Y,Z,W,H,D");
    refused("--region", "0,0,0,8,8,8,", "X,Y,Z,W,H,D");
    refused("--region-origin", "1,-2,3", "X,Y,Z");
    refused("--region-size", "8x0x8", "XxYxZ");
    refused("--eye", "1,2", "X,Y,Z");
    refused("--frame-ep", "frames", "an endpoint");
    refused("--balance", "maybe", "on|off");
}

/* --iso, --opacity, --color: comma lists, one entry per surface. */
static void surfaces(void)
{
    struct rtp_view_opts o;
    struct rtp_diag d;
    refused("--iso", "300,,-500", "entry 2 is empty");
    refused("--iso", "1,2,3,4,5", "more than 4 entries");
    refused("--iso", "300,x", "entry 2 'x' is not a finite number");
    refused("--opacity", "1,1.5", "entry 2 '1.5' not in [0, 1]");
    refused("--opacity", "-0.1", "entry 1 '-0.1' not in [0, 1]");
    refused("--opacity", "nan", "entry 1 'nan' not in [0, 1]");
    refused("--color", "e8d8c0,d0806", "entry 2 'd0806' is not a colour RRGGBB");
    refused("--colour", "e8d8cg", "entry 1 'e8d8cg' is not a colour");
    int rc = parse(&o, "--iso 300,-500 --opacity 1,0.3 --color e8d8c0,#d0806e", &d);
    const struct rtp_surface *s = o.view.surf;
    tap_ok(rc == 0 && o.niso == 2 && o.nopacity == 2 && o.ncolor == 2 && s[0].iso == 300.0f &&
               s[1].iso == -500.0f && s[1].opacity == 0.3f && s[0].rgb[0] == 0xe8 / 255.0f &&
               s[1].rgb[2] == 0x6e / 255.0f,
           "--iso 300,-500 --opacity 1,0.3 --color e8d8c0,#d0806e: two surfaces (%s)", d.msg);
    rc = parse(&o,
               "--pub ipc://p --frame-ep ipc://f --ctl ipc://c --loader ipc://l --iso 1,2 "
               "--opacity 1,0.5,0.2",
               &d);
    rc = rc ? rc : rtp_view_opts_check(&o, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "--opacity has 3 entries but there are 2 surfaces"),
           "more opacities than isovalues: %s", d.msg);
    rc = parse(&o,
               "--pub ipc://p --frame-ep ipc://f --ctl ipc://c --loader ipc://l "
               "--color 112233,445566",
               &d);
    rc = rc ? rc : rtp_view_opts_check(&o, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "--color has 2 entries but there is 1 surface"),
           "two colours, default isovalue: %s", d.msg);
    struct rtp_view v = {.nsurf = 3};
    for (int i = 0; i < 3; i++) {
        v.surf[i].iso = 100.0f * (float)(i + 1);
        memcpy(v.surf[i].rgb, rtp_surf_palette[i], sizeof v.surf[i].rgb);
        v.surf[i].opacity = rtp_surf_default_opacity((uint32_t)i);
    }
    char buf[256];
    rtp_view_surfaces_flags(&v, buf, sizeof buf);
    tap_ok(!strcmp(buf, "--iso 100,200,300 --opacity 1,0.3,0.3 --color e6ccb2,d1806e,739ed9"),
           "the surfaces as flags (defaults: opacity 1, then 0.3; the palette): '%s'", buf);
}

static void fields(void)
{
    struct rtp_view_opts o;
    struct rtp_diag d;
    int rc = parse(&o,
                   "--pub ipc://p --frames-ep ipc://f --ctl ipc://c --loader=tcp://h:1 -r 3 "
                   "-t object -w 64x32 --iso -2.5 --nth 2 --shade curvature-mean --filter "
                   "trilinear --step 0.25 --fov=30 --region 1,2,3,4,5,6 --eye 1,2,3 --center "
                   "4,5,6 --deadline-ms 900 --timeout-ms 1500 --max-in-flight 3 -v",
                   &d);
    const struct rtp_view *v = &o.view;
    tap_ok(rc == 0 && !strcmp(o.drv.pub_ep, "ipc://p") && !strcmp(o.drv.frames_ep, "ipc://f") &&
               !strcmp(o.drv.ctl_ep, "ipc://c") && !strcmp(o.drv.loader_ep, "tcp://h:1"),
           "endpoints, --frames-ep and --flag=value (%s)", d.msg);
    tap_ok(o.drv.nraycasters == 3 && v->decomp == RTP_DECOMP_OBJECT && v->width == 64 &&
               v->height == 32 && o.have_iso && v->surf[0].iso == -2.5f && v->nth == 2 &&
               v->shade == RTP_SHADE_CURV_MEAN && v->filter == RTP_FILTER_TRILINEAR &&
               v->step == 0.25f && v->fov_deg == 30.0f,
           "render state lands in the view");
    tap_ok(o.have_region_origin && o.have_region_size && v->region_origin[0] == 1 &&
               v->region_origin[2] == 3 && v->region_size[0] == 4 && v->region_size[2] == 6,
           "--region sets origin and size");
    tap_ok(o.have_eye && o.have_center && v->eye[1] == 2 && v->center[2] == 6,
           "--eye and --center");
    tap_ok(v->deadline_ms == 900 && o.timeout_ms == 1500 && o.drv.max_in_flight == 3 &&
               o.drv.verbose == 1,
           "deadline, timeout, frames in flight, verbose");
    tap_ok(rtp_view_opts_check(&o, &d) == 0, "all four endpoints: check passes");

    rc = parse(&o, "--region-size 8x9x10 --region-origin 1,2,3", &d);
    tap_ok(rc == 0 && o.have_region_size && o.have_region_origin && o.view.region_size[1] == 9 &&
               o.view.region_origin[2] == 3,
           "--region-size and --region-origin apart");
    rc = parse(&o, "", &d);
    bool def_on = rc == 0 && !o.drv.no_balance;
    rc = parse(&o, "--balance off", &d);
    bool off = rc == 0 && o.drv.no_balance;
    rc = parse(&o, "--balance=on", &d);
    tap_ok(def_on && off && rc == 0 && !o.drv.no_balance,
           "--balance: on by default, off, --balance=on");
    rc = parse(&o, "-s 8x9x10", &d);
    tap_ok(rc == 0 && o.have_region_size && !o.have_region_origin, "-s sets the size alone");

    rc = parse(&o, "", &d);
    tap_ok(rc == 0 && rtp_view_opts_timeout_ms(&o) == RTP_VIEW_TIMEOUT_MS &&
               RTP_VIEW_TIMEOUT_MS == 30000 && !o.drv.max_in_flight,
           "defaults: handshake limit 30000 ms, frames in flight left to the program");
    rc = rtp_view_opts_check(&o, &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "--pub, --frame-ep, --ctl and --loader are required"),
           "missing endpoints: %s", d.msg);

    rc = parse(&o, "--bogus 1", &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "unknown flag '--bogus'"), "unknown flag: %s", d.msg);
    rc = parse(&o, "--nth", &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "--nth needs a value"), "missing value: %s", d.msg);
    rc = parse(&o, "stray", &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "unexpected argument 'stray'"), "stray: %s", d.msg);
    rc = parse(&o, "-v=1", &d);
    tap_ok(rc == RTP_EINVAL, "-v=1 is not a flag: %s", d.msg);
    rc = parse(&o, "--verbose=1", &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "takes no value"), "--verbose=1: %s", d.msg);
    rc = parse(&o, "--frames 3", &d);
    tap_ok(rc == RTP_EINVAL && strstr(d.msg, "unknown flag '--frames'"),
           "--frames is no shared flag (rtp-snap's count only): %s", d.msg);
    tap_ok(rtp_view_opts_takes_value("--fov") && !rtp_view_opts_takes_value("-v") &&
               !rtp_view_opts_takes_value("--out"),
           "takes_value knows the shared flags");
    rc = rtp_view_opts_set(&o, "--nth", "4", &d);
    tap_ok(rc == 0 && o.view.nth == 4 && rtp_view_opts_set(&o, "--out", "x", &d) == 1,
           "rtp_view_opts_set: a shared flag set, another left to the caller");
}

struct own_ctx {
    const char *out;
    int quiet;
};

static int own_fn(void *ctx, int id, const char *flag, const char *val, struct rtp_diag *d)
{
    struct own_ctx *c = ctx;
    (void)flag;
    (void)d;
    if (id == 1)
        c->out = val;
    else if (id == 2)
        c->quiet++;
    else if (id == 3)
        return 7;
    return 0;
}

static void own_flags(void)
{
    static const struct rtp_view_flag own[] = {
        {"--out", "-o", true, 1}, {"--quiet", NULL, false, 2}, {"--help", "-h", false, 3}};
    char *argv1[] = {"prog", "--out=dir", "--nth", "3", "--quiet", "-o", "d2", NULL};
    struct rtp_view_opts o;
    struct rtp_diag d = {{0}};
    struct own_ctx c = {0};
    memset(&o, 0, sizeof o);
    int rc = rtp_view_opts_parse(&o, 7, argv1, own, 3, own_fn, &c, &d);
    tap_ok(rc == 0 && c.out && !strcmp(c.out, "d2") && c.quiet == 1 && o.view.nth == 3,
           "own flags beside shared ones, later wins (%s)", d.msg);
    char *argv2[] = {"prog", "-h", "--bogus", NULL};
    rc = rtp_view_opts_parse(&o, 3, argv2, own, 3, own_fn, &c, &d);
    tap_ok(rc == 7, "an own flag's positive value stops parsing (--help)");
}

static void median(void)
{
    float a[] = {5, 1, 3}, b[] = {4, 1, 3, 2}, c[] = {7};
    tap_ok(rtp_driver_median(a, 3) == 3 && rtp_driver_median(b, 4) == 2.5f &&
               rtp_driver_median(c, 1) == 7 && rtp_driver_median(NULL, 0) == 0,
           "median: odd, even (mean of the middle two), one, none");
}

/* Runs "BIN ARGS" and returns its stderr's first line after "prog: ". */
static int run(const char *bin, const char *args, char *line, size_t cap)
{
    char cmd[2048];
    snprintf(cmd, sizeof cmd, "%s %s 2>&1 >/dev/null", bin, args);
    FILE *p = popen(cmd, "r");
    line[0] = 0;
    if (!p)
        return -1;
    if (!fgets(line, (int)cap, p))
        line[0] = 0;
    line[strcspn(line, "\n")] = 0;
    int st = pclose(p);
    char *colon = strstr(line, ": ");
    if (colon)
        memmove(line, colon + 2, strlen(colon + 2) + 1);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

static void both_programs(const char *argv0)
{
    char dir[1024], snap[1100], gui[1100];
    snprintf(dir, sizeof dir, "%s", argv0);
    snprintf(snap, sizeof snap, "%s/rtp-snap", dirname(dir));
    snprintf(gui, sizeof gui, "%s/rtp-viewer", dir);
    if (access(snap, X_OK) || access(gui, X_OK)) {
        tap_ok(true, "# SKIP rtp-snap and rtp-viewer not both built beside %s", argv0);
        return;
    }
    static const char *bad[] = {
        "--fov 180",       "--fov 0",          "--region -1,0,0,8,8,8", "--region-size 0x1x1",
        "--timeout-ms 0",  "--in-flight 17",   "--max-in-flight 0",     "--nth 9",
        "--size 9000x10",  "--raycasters 300", "--deadline-ms 0",       "--step 9",
        "--frame-ep nope", "--iso x",          "--bogus-flag",          "--shade toon",
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char a[256], b[256];
        int sa = run(snap, bad[i], a, sizeof a), sb = run(gui, bad[i], b, sizeof b);
        tap_ok(sa == 2 && sb == 2 && a[0] && !strcmp(a, b),
               "%s: both exit 2 with one message (snap %d '%s', viewer %d '%s')", bad[i], sa, a, sb,
               b);
    }
    char a[256];
    int st = run(gui, "--frames 3", a, sizeof a);
    tap_ok(st == 2 && strstr(a, "--frames") && strstr(a, "--frame-ep"),
           "rtp-viewer --frames: refused, pointing at --frame-ep (%d '%s')", st, a);
    st = run(snap, "--frames 0", a, sizeof a);
    tap_ok(st == 2 && strstr(a, "--frames 0: want 1..100000"), "rtp-snap --frames 0: '%s'", a);
    st = run(snap, "--fov 170", a, sizeof a);
    char b[256];
    int st2 = run(gui, "--fov 170", b, sizeof b);
    tap_ok(st == 2 && st2 == 2 && strstr(a, "required") && strstr(b, "required"),
           "--fov 170 accepted by both (then the endpoints are missing)");
}

int main(int argc, char **argv)
{
    (void)argc;
    ranges();
    fields();
    surfaces();
    own_flags();
    median();
    both_programs(argv[0]);
    return tap_done();
}
