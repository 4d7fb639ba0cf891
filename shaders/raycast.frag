// Isosurface ray casting (seed chapter 2, docs/CONVENTIONS.md): one ray per
// pixel, slab test against the region, march on the region's sample grid,
// min-max empty-space skipping, n-th crossing, Illinois regula falsi,
// shading. Each layer output packs (depth, k1, k2 as float bits; colour
// 0x00RRGGBB).

// (the ray basis u_eye, u_f, u_ra, u_ua, u_img, u_tile: lib/ray.glsl)
uniform vec3 u_rlo, u_rhi;           // region box (world)
uniform vec3 u_blo, u_bhi;           // owned box clamped to the region (world)
uniform vec3 u_olo, u_ohi;           // owned box (voxels; +-1e30 on region faces)
uniform vec3 u_isp;                  // 1 / spacing
uniform vec3 u_sp;                   // spacing
uniform vec3 u_dlo;                  // delivered box origin (voxels)
uniform float u_step;                // voxels
uniform float u_iso;                 // texture units
uniform vec3 u_rgb[4];               // Phong base colours (RTP_MULTI: sorted as u_isos)
#ifdef RTP_MULTI
// several surfaces (docs/CONVENTIONS.md, "Several surfaces"): the shown
// ones sorted by isovalue, unused slots at +3e38 (never crossed)
uniform vec4 u_isos;                 // texture units
uniform vec4 u_alpha;                // opacities
uniform ivec4 u_sidx;                // index in the FRAME_REQ's surf[]
uniform int u_nsurf;                 // shown surfaces, 0..4
uniform int u_nth;                   // crossings stripped before the blend + 1
#endif
uniform int u_first;                 // first crossing written (1-based)
uniform int u_nlayers;               // crossings written, 1..8
uniform int u_shade;
uniform usampler3D u_grid;           // (distance << 2) | class per block
uniform sampler3D u_lip;             // bounds of |df/dx|, |df/dy|, |df/dz| per block
uniform ivec3 u_gdim;
uniform vec3 u_igdim;                // 1 / u_gdim
uniform float u_block;
uniform float u_iblock;              // 1 / u_block
uniform float u_D;                   // 0.1 |region diagonal|
uniform float u_near, u_far;
#ifdef RTP_PROXY
uniform sampler2D u_proxy;           // distance to the first non-below block
#endif
#ifdef RTP_OCC
// object space (raycaster/README.md, "Occlusion"): the distance to the
// nearest inset face of a block of the whole volume above the isovalue;
// the ray's first crossing lies before it plus u_occ_margin
uniform sampler2D u_occ;
uniform float u_occ_margin;          // world
#endif

// RTP_MULTI: every crossing of any isovalue, up to 8 layers, each tagged
// with its surface (bits 24..31 of the colour word)
#if defined(RTP_MULTI) && defined(RTP_ONE_LAYER)
#error "RTP_MULTI writes 8 layers"
#endif

// RTP_ONE_LAYER: the framelet has one layer (nth-hit screen tiles and
// single-hit bricks), so the shader keeps one result and writes one output
#ifdef RTP_ONE_LAYER
#define RTP_NL 1
#else
#define RTP_NL 8
#endif
layout(location = 0) out uvec4 o_layer[RTP_NL];

#ifndef RTP_LIP_BLOCKS
#define RTP_LIP_BLOCKS 3 // blocks one Lipschitz jump may cross
#endif

// with the proxy, the runtime's depth test (GREATER against the proxy
// pass's depth) rejects pixels without a face before the shader runs
#if defined(RTP_PROXY) && !defined(RTP_COUNT) && !defined(RTP_NO_EARLYZ)
#if __VERSION__ >= 420
layout(early_fragment_tests) in;
#endif
#endif

// RTP_FIRST_STOP: a brick's ray (one opaque surface, the first crossing,
// one layer) stops at its first sample at or above the isovalue that is
// not a crossing it owns. Exact: with sample 0's virtual predecessor below
// (docs/CONVENTIONS.md), a sample at or above the isovalue has the ray's
// first crossing at or before it. Every sample this march passed before
// was below, not owned, or an owned crossing (which it would have taken),
// and the samples before the march's start are either before the owned
// box (2 samples of margin) or in below blocks (the proxy); so the first
// crossing belongs to another brick, whose hit is nearer than any later
// one here (a crossing's depth lies in its step [t_{k-1}, t_k]) and wins
// the compositor's depth test. A rear brick's ray that starts inside the
// solid thus leaves at once instead of marching on to the head's back.
// Several layers (nth > 1), several surfaces and the whole region keep the
// full march; RTP_NO_FIRST_STOP (measurements only) turns it off.
//
// Only samples whose values are exact count: those within a voxel of the
// owned box ([tx0, tx1) along the ray), whose cubic support lies inside
// the ghosts (at least 3 voxels, docs/CONVENTIONS.md). The march's first
// sample, two steps before the box, and the proxy's start can lie farther
// out, where the brick's texture clamps at its delivered box: a thin sheet
// at that edge would look like solid there. The stop comes at such a
// sample evaluated at or above the isovalue, or skipped in an above block
// or by a Lipschitz jump from a value at or above it (the samples skipped
// keep that sign), as tests/lib/ref.c's brick mode checks every sample.
#if defined(RTP_ONE_LAYER) && !defined(RTP_WHOLE) && !defined(RTP_MULTI)
#ifndef RTP_NO_FIRST_STOP
#define RTP_FIRST_STOP 1
#endif
#endif

// RTP_STATS (measurements only, rtp_rc_desc.defines): instead of its
// shading, every ray writes what its march did into layer 0 (y: field
// evaluations | after the first non-owned sample at or above the
// isovalue << 16; z: skip iterations | after that sample << 8 | Lipschitz
// jumps << 16 | flags << 24; w: evaluations before the owned box),
// discarded rays too. RTP_EMPTY discards every ray at once (a framelet's
// fixed cost), RTP_NO_HIT_WORK skips the refinement and shading of a hit
#ifdef RTP_STATS
uint st_pre = 0u, st_ev = 0u, st_evd = 0u, st_sk = 0u, st_skd = 0u, st_lip = 0u, st_fl = 0u;
bool st_dead = false;
#define ST_FL_START_ABOVE 1u // the march's first sample is at or above the isovalue
#define ST_FL_HIT 2u         // an owned crossing was found
#define ST_FL_DEAD 4u        // a non-owned sample at or above the isovalue was met
#define ST_FL_CULLED 8u      // the occluder's limit discarded the ray before the march
uvec4 st_pack(float depth)
{
    return uvec4(floatBitsToUint(depth), min(st_ev, 65535u) | min(st_evd, 65535u) << 16,
                 min(st_sk, 255u) | min(st_skd, 255u) << 8 | min(st_lip, 255u) << 16 |
                     st_fl << 24,
                 min(st_pre, 0xffffffu));
}
#define LEAVE { o_layer[0] = st_pack(1.0 / 0.0); return; }
#else
#define LEAVE discard
#endif

vec3 g_d;

// Block b's entry of the skip grid and of the derivative bounds: through
// the textures' nearest filtering at the block's centre, which llvmpipe
// runs at 0.55 of the cost of texelFetch's integer path (the same texel;
// RTP_TEXELFETCH: the old path, for measurements)
#ifdef RTP_TEXELFETCH
#define GRID_CELL(b) texelFetch(u_grid, ivec3(b), 0).r
#define LIP_BOUND(b) texelFetch(u_lip, ivec3(b), 0).xyz
#else
#define GRID_CELL(b) textureLod(u_grid, ((b) + 0.5) * u_igdim, 0.0).r
#define LIP_BOUND(b) textureLod(u_lip, ((b) + 0.5) * u_igdim, 0.0).xyz
#endif

// RTP_WHOLE: the owned box is the whole region (u_olo = -1e30, u_ohi =
// 1e30), so every sample is owned and the tests fold away
#ifdef RTP_WHOLE
#define OWNED(v) true
#else
#define OWNED(v) (all(greaterThanEqual(v, u_olo)) && all(lessThan(v, u_ohi)))
#endif

// Variants (#defines the runtime puts after #version): RTP_CUBIC (else
// trilinear), RTP_SKIP (empty-space skipping), RTP_HESS (curvature shading),
// RTP_COUNT (fetch counter), RTP_PROXY (march starts at the rasterized
// first non-below block), RTP_OCC (object space: rays behind a proven
// crossing leave), RTP_WHOLE and RTP_ONE_LAYER (below and above); from
// them follows RTP_FIRST_STOP (below).
// llvmpipe executes both sides of every branch for all 8 lanes of a SIMD
// group, so anything not needed is compiled out and the march loop holds
// nothing but the march.
float field_q(vec3 q)
{
#ifdef RTP_CUBIC
    return rtp_cubic(q);
#else
    return rtp_linear(q);
#endif
}

float field_t(float t)
{
    return field_q((u_eye + t * g_d) * u_isp - u_dlo);
}

uint pack_rgb(vec3 c)
{
    uvec3 u = uvec3(floor(clamp(c, 0.0, 1.0) * 255.0 + 0.5));
    return (u.r << 16) | (u.g << 8) | u.b;
}

uvec4 shade_hit(float t, vec3 base)
{
    vec3 q = (u_eye + t * g_d) * u_isp - u_dlo;
#ifdef RTP_HESS
    bool want_h = true;
#else
    bool want_h = false;
#endif
    vec3 gv;
    mat3 Hv;
#ifdef RTP_DERIV8
    rtp_cubic_deriv8(q, want_h, gv, Hv); // measurements only
#else
    rtp_cubic_deriv(q, want_h, gv, Hv);
#endif
    vec3 g = gv * u_isp; // chain rule: d/dx = (1/s) d/dv
    float gl = length(g);
    vec3 n = gl > 0.0 ? -g / gl : -g_d;
    vec2 k = vec2(0.0);
    if (want_h) {
        mat3 S = mat3(u_isp.x, 0.0, 0.0, 0.0, u_isp.y, 0.0, 0.0, 0.0, u_isp.z);
        k = rtp_curvatures(g, S * Hv * S);
    }
    vec3 c = rtp_shade(u_shade, n, g_d, t, k, u_D, u_near, u_far, base);
    return uvec4(floatBitsToUint(t), floatBitsToUint(k.x),
                 floatBitsToUint(k.y), pack_rgb(c));
}

#ifdef RTP_MULTI
// How many of the shown isovalues f is at or above.
int band_of(float f)
{
    return int(f >= u_isos.x) + int(f >= u_isos.y) + int(f >= u_isos.z) +
           int(f >= u_isos.w);
}

// Distance of f to the nearest shown isovalue (unused slots: huge).
float iso_gap(float f)
{
    vec4 d = abs(u_isos - vec4(f));
    return min(min(d.x, d.y), min(d.z, d.w));
}

// The crossing of iso between (ta, fa < iso) and (tb, fb >= iso): the
// Illinois regula falsi of the single surface, for this isovalue.
float refine_iso(float iso, float ta, float fa, float tb, float fb)
{
    int side = 0;
    for (int i = 0; i < 3; i++) {
        float tm = ta + (tb - ta) * (iso - fa) / max(fb - fa, 1e-30);
        float fm = field_t(tm);
        if (fm < iso) {
            ta = tm;
            fa = fm;
            if (side < 0)
                fb = iso + 0.5 * (fb - iso);
            side = -1;
        } else {
            tb = tm;
            fb = fm;
            if (side > 0)
                fa = iso + 0.5 * (fa - iso);
            side = 1;
        }
    }
    return fb == fa ? tb : ta + (tb - ta) * (iso - fa) / (fb - fa);
}
#endif

void main()
{
#ifdef RTP_EMPTY
    discard; // measurements: what a framelet costs without its rays
#ifdef RTP_EMPTY_RETURN
    return;
#endif
#endif
    uvec4 res[RTP_NL];
    uvec4 none = uvec4(0x7f800000u, 0u, 0u, 0u); // +inf depth
    for (int l = 0; l < RTP_NL; l++)
        res[l] = none;

    g_d = pixel_dir();
    vec3 dsafe = dir_nonzero(g_d);
    vec3 inv = 1.0 / dsafe;
    float t_in = slab_entry(u_rlo, u_rhi, inv);
    float t_out = slab_exit(u_rlo, u_rhi, inv);
    float t0 = max(t_in, 0.0);
    int count = 0;
#ifndef RTP_COUNT
    if (!(t_out > t0))
        LEAVE; // misses the region: stays cleared
#endif

    if (t_out > t0) {
        float dt = u_step / length(g_d * u_isp);
#ifdef RTP_SKIP
        vec3 uvox = abs(normalize(g_d * u_isp)); // ray direction, voxel space
        // per ray, for the block walks: which face of a block the ray
        // leaves through per axis (far), a block's size in world units,
        // the distance across one (tdel), the step between neighbours
        vec3 far = step(vec3(0.0), dsafe);
        vec3 bsz = u_block * u_sp;
        vec3 tdel = abs(bsz * inv);
        vec3 bstep = 2.0 * far - 1.0;
        vec3 dle = u_dlo * u_sp - u_eye; // block coordinates -> eye-relative
        vec3 faroff = far * bsz + dle;
#endif
        float tb_in = slab_entry(u_blo, u_bhi, inv);
#ifdef RTP_OCC
        // the first crossing (some brick's) lies at or before tlim - 3 dt;
        // every hit this brick owns lies at or after tb_in - dt, and one
        // after tlim - 2 dt loses the compositor's nearest depth: rays
        // wholly behind it leave, the others march no further
        float tlim = texelFetch(u_occ, ivec2(gl_FragCoord.xy), 0).r + u_occ_margin + 3.0 * dt;
        if (tlim < tb_in) {
#ifdef RTP_STATS
            st_fl |= ST_FL_CULLED;
#endif
            LEAVE;
        }
        t_out = min(t_out, tlim);
#endif
        float tb_out = min(slab_exit(u_blo, u_bhi, inv), t_out);
#ifdef RTP_FIRST_STOP
        float tx0 = slab_entry(u_blo - u_sp, u_bhi + u_sp, inv);
        float tx1 = slab_exit(u_blo - u_sp, u_bhi + u_sp, inv);
#endif
        // start two samples before the owned box: the first one only gives
        // its successor a predecessor (and is never owned); k = 0 has a
        // virtual predecessor below the isovalue
        float idt = 1.0 / dt;
        int k = max(int(floor((tb_in - t0) * idt)) - 2, 0);
        bool have_prev = k == 0;
        bool prev_above = false;
        bool prev_known = false; // prev_f is f(t_{k-1})
#ifdef RTP_PROXY
        // every sample before tpx lies in a below block (the proxy faces are
        // widened, and two samples of margin absorb rounding): start there,
        // with a predecessor below; no non-below block at all: no hit
        float tpx = texelFetch(u_proxy, ivec2(gl_FragCoord.xy), 0).r;
#ifndef RTP_COUNT
        if (!(tpx - 2.0 * dt < t_out))
            LEAVE;
#endif
        int kp = int(floor((min(tpx, t_out) - t0) * idt)) - 2;
        if (kp > k) {
            k = kp;
            have_prev = true;
        }
#endif
        float prev_f = 0.0;
        bool seen = false;
#ifdef RTP_MULTI
        int prev_band = 0; // band_of(f(t_{k-1}))
        int cb_lo = 0, cb_hi = 0; // the bands a found step goes from, to
        float A = 0.0;     // opacity so far of the crossings blended
        int l = 0;
        for (int it = 0; it < RTP_NL && l < min(u_nlayers, RTP_NL); it++) {
#else
        for (int l = 0; l < min(u_nlayers, RTP_NL); l++) {
#endif
            bool found = false;
            bool want_prev = false;
            float fb = 0.0;
            // the march: find the next owned crossing (k-1 -> k) to show
            for (;;) {
                float t = t0 + float(k) * dt;
                vec3 v = (u_eye + t * g_d) * u_isp;
                bool owned = OWNED(v);
                bool stop = !(t < t_out) || (!owned && (seen || t > tb_out));
#ifdef RTP_SKIP
                // inner loop over inactive blocks (cheap: one grid fetch),
                // so lanes that skip do not drag the others through
                // evaluations
                vec3 b = floor((v - u_dlo) * u_iblock);
                while (!stop && !want_prev) {
                    uint cell = 0u;
                    if (all(greaterThanEqual(b, vec3(0.0))) &&
                        all(lessThan(b, vec3(u_gdim))))
                        cell = GRID_CELL(b);
                    if ((cell & 3u) == 0u)
                        break;
                    bool up = (cell & 3u) == 2u;
                    seen = seen || owned;
#ifdef RTP_MULTI
                    // the block's band: below 0, above u_nsurf, between
                    // (class 3, two isovalues only) 1; a crossing into a
                    // higher band is evaluated below
                    int bband = (cell & 3u) == 1u ? 0 : up ? u_nsurf : 1;
                    if (bband > prev_band && owned && have_prev)
                        break;
                    up = bband == u_nsurf;
#else
                    // a crossing into an above block: evaluate it below,
                    // with the others (its value is needed anyway)
                    if (up && !prev_above && owned && have_prev)
                        break;
#ifdef RTP_STATS
                    if (up && !st_dead) {
                        st_dead = true;
                        st_fl |= ST_FL_DEAD | (st_ev + st_sk == 0u ? ST_FL_START_ABOVE : 0u);
                    }
#endif
#endif
#ifdef RTP_STATS
                    st_sk++;
                    if (st_dead)
                        st_skd++;
#endif
                    // every sample inside the cube of (2 dist - 1)^3
                    // inactive blocks around b has this sign: jump to the
                    // first sample of the same grid past it (a small margin
                    // keeps the skipped ones inside)
                    float dist = float(cell >> 2);
                    vec3 clo = ((b - (dist - 1.0)) * u_block + u_dlo) * u_sp;
                    vec3 chi = ((b + dist) * u_block + u_dlo) * u_sp;
                    float te = slab_exit(clo, chi, inv);
                    int kn = max(int(ceil((te - t0) * idt - 0.01)), k + 1);
#ifdef RTP_FIRST_STOP
                    // samples k .. kn - 1 are all at or above the isovalue
                    if (up && u_first == 1 && t < tx1 && t0 + float(kn - 1) * dt >= tx0) {
                        stop = true;
                        break;
                    }
#endif
                    k = kn;
                    prev_above = up;
#ifdef RTP_MULTI
                    prev_band = bband;
#endif
                    prev_known = false;
                    have_prev = true;
                    t = t0 + float(k) * dt;
                    v = (u_eye + t * g_d) * u_isp;
                    owned = OWNED(v);
                    stop = !(t < t_out) || (!owned && (seen || t > tb_out));
                    b = floor((v - u_dlo) * u_iblock);
                }
#endif
                if (stop)
                    break;
                seen = seen || owned;
                // one evaluation per iteration, shared by the SIMD group:
                // sample k, or the predecessor of a crossing at k whose
                // value was skipped (then the crossing is complete)
                float tp = t0 + float(k - 1) * dt;
                vec3 ve = want_prev ? (u_eye + tp * g_d) * u_isp : v;
                float f = field_q(ve - u_dlo);
#ifdef RTP_STATS
                st_ev++;
                if (!seen)
                    st_pre++;
                if (st_dead)
                    st_evd++;
#endif
                if (want_prev) {
                    prev_f = f;
                    prev_known = true;
                    found = true;
                    break;
                }
#ifdef RTP_MULTI
                int bnd = band_of(f);
                bool above = bnd == u_nsurf;
                if (bnd > prev_band && owned && have_prev) {
                    cb_lo = prev_band;
                    cb_hi = bnd;
                    fb = f;
                    if (k > 0 && !prev_known) {
                        want_prev = true;
                        continue;
                    }
                    found = true;
                    break;
                }
                prev_band = bnd;
#else
                bool above = f >= u_iso;
                if (above && !prev_above && owned && have_prev) {
                    count++;
                    if (count >= u_first) {
                        fb = f;
                        if (k > 0 && !prev_known) {
                            want_prev = true;
                            continue;
                        }
                        found = true;
                        break;
                    }
                }
#ifdef RTP_FIRST_STOP
                if (above && u_first == 1 && t >= tx0 && t < tx1)
                    break; // see RTP_FIRST_STOP: found stays false
#endif
#ifdef RTP_STATS
                if (above && !st_dead) {
                    st_dead = true;
                    st_fl |= ST_FL_DEAD | (st_ev + st_sk == 1u ? ST_FL_START_ABOVE : 0u);
                }
#endif
#endif
                prev_above = above;
                prev_f = f;
                prev_known = true;
                have_prev = true;
                k++;
#if defined(RTP_SKIP) && !defined(RTP_NOLIP)
                // Lipschitz jump from the evaluated sample ke = k - 1: in
                // block b |df/dx_a| <= D_a, so along the ray (unit u in voxel
                // space) |df/ds| <= L = sum |u_a| D_a; the samples reached
                // while the summed bound (L step per sample, per block it
                // crosses) stays under |iso - f| keep the sign of f. The
                // blocks after b come by 3D-DDA, for up to RTP_LIP_BLOCKS:
                // tx is where the ray leaves the current block through each
                // axis' far face, tdel the distance across a block, and the
                // axes whose face comes first step. The margins absorb
                // rounding
                float ke = float(k - 1), s_in = ke, acc = 0.0;
#ifdef RTP_MULTI
                float bud = 0.99 * iso_gap(f), kmax = ke;
#else
                float bud = 0.99 * abs(u_iso - f), kmax = ke;
#endif
                vec3 bb = b;
                vec3 tx = (bb * bsz + faroff) * inv;
                float Ls;
                for (int j = 0; j < RTP_LIP_BLOCKS; j++) {
                    if (!(all(greaterThanEqual(bb, vec3(0.0))) &&
                          all(lessThan(bb, vec3(u_gdim)))))
                        break; // outside the grid: no bound
                    Ls = u_step * max(dot(LIP_BOUND(bb), uvox), 1e-20);
                    float te = min(min(tx.x, tx.y), tx.z);
                    float se = max((te - t0) * idt, s_in);
                    float lim = s_in + (bud - acc) / Ls;
                    kmax = max(kmax, min(floor(lim), ceil(se - 0.01) - 1.0));
                    if (!(lim >= se))
                        break; // the bound runs out inside bb
                    acc += Ls * (se - s_in);
                    s_in = se;
                    vec3 adv = vec3(lessThanEqual(tx, vec3(te)));
                    bb += adv * bstep;
                    tx += adv * tdel;
                }
                if (kmax >= float(k)) {
#ifdef RTP_FIRST_STOP
                    // samples k .. kmax keep the sign of f
                    if (f >= u_iso && u_first == 1 && t0 + float(k) * dt < tx1 &&
                        t0 + kmax * dt >= tx0)
                        break;
#endif
                    k = int(kmax) + 1;
                    prev_known = false;
#ifdef RTP_STATS
                    st_lip++;
#endif
                }
#endif
            }
            // llvmpipe runs every instruction a lane of the SIMD group needs;
            // a discard of every lane skips the rest, so pixels without a
            // first hit leave now (the targets were cleared to "no hit")
#ifndef RTP_COUNT
            if (!found && l == 0)
                LEAVE;
#endif
            if (!found)
                break;
#ifdef RTP_MULTI
            // every isovalue the step k-1 -> k crosses upward is its own
            // crossing: refine each, order them along the ray, keep them
            // (tagged) until 8 are kept or the blend is opaque
            float tb_m = t0 + float(k) * dt;
            float th_m[4];
            int j_m[4];
            int nm = 0;
            for (int j = 0; j < 4; j++) {
                if (j < cb_lo || j >= cb_hi)
                    continue;
                float th = tb_m;
                if (k > 0)
                    th = refine_iso(u_isos[j], t0 + float(k - 1) * dt, prev_f, tb_m, fb);
                int q = nm++;
                while (q > 0 && th_m[q - 1] > th) {
                    th_m[q] = th_m[q - 1];
                    j_m[q] = j_m[q - 1];
                    q--;
                }
                th_m[q] = th;
                j_m[q] = j;
            }
            for (int q = 0; q < nm && l < min(u_nlayers, RTP_NL) && A < 0.995; q++) {
                int j = j_m[q];
                uvec4 hv = shade_hit(th_m[q], u_rgb[j]);
                hv.w |= uint(u_sidx[j]) << 24;
                res[l] = hv;
                l++;
                count++;
                if (count >= u_nth)
                    A += (1.0 - A) * u_alpha[j];
            }
            if (A >= 0.995)
                break;
            prev_above = cb_hi == u_nsurf;
            prev_band = cb_hi;
            prev_f = fb;
            prev_known = true;
            k++;
#else
            // refine (Illinois regula falsi, docs/CONVENTIONS.md; each
            // point evaluated once) and shade
            float tb = t0 + float(k) * dt;
            float th = tb;
#ifndef RTP_NO_HIT_WORK
            if (k > 0) {
                float ta = t0 + float(k - 1) * dt;
                float fa = prev_f; // both ends known: no evaluation here
                float fb0 = fb;
                // Illinois: an end kept twice in a row has its distance to
                // the isovalue halved (should fa round onto it, tm = ta)
                int side = 0; // the end replaced last: -1 a, +1 b
                for (int i = 0; i < 3; i++) {
                    float tm = ta + (tb - ta) * (u_iso - fa) / max(fb - fa, 1e-30);
                    float fm = field_t(tm);
                    if (fm < u_iso) {
                        ta = tm;
                        fa = fm;
                        if (side < 0)
                            fb = u_iso + 0.5 * (fb - u_iso);
                        side = -1;
                    } else {
                        tb = tm;
                        fb = fm;
                        if (side > 0)
                            fa = u_iso + 0.5 * (fa - u_iso);
                        side = 1;
                    }
                }
                th = fb == fa ? tb : ta + (tb - ta) * (u_iso - fa) / (fb - fa);
                fb = fb0;
            }
#endif
#ifdef RTP_NO_HIT_WORK
            res[l] = uvec4(floatBitsToUint(tb), 0u, 0u, 0xffffffu); // measurements
#else
            res[l] = shade_hit(th, u_rgb[0]);
#endif
            // go on after sample k, which is at or above the isovalue
            prev_above = true;
            prev_f = fb;
            prev_known = true;
            k++;
#endif
        }
    }
#ifdef RTP_COUNT
    res[0].z = uint(rtp_nfetch);
#endif
#ifdef RTP_STATS
    if (res[0].x != none.x)
        st_fl |= ST_FL_HIT;
    res[0] = st_pack(uintBitsToFloat(res[0].x));
#endif
    for (int l = 0; l < RTP_NL; l++)
        o_layer[l] = res[l];
}
