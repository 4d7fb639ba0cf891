// Reject pass (object space, raycaster/README.md "Occlusion"): after the
// proxy and occluder passes, the pixels whose ray raycast.frag would leave
// before its march (the occluder's limit lies before the owned box, or
// before the proxy's first non-below block) get depth 1 in the proxy's
// depth buffer, so the ray-casting triangle's depth test GREATER rejects
// them before its shader runs. A rejected pixel costs llvmpipe nothing; one
// that reaches raycast.frag and leaves at once still runs all of its code
// outside loops under an empty mask (rc-bench --causes: "discard at once").
// The tests are raycast.frag's, on the same inputs (the ray from
// lib/ray.glsl), so the picture is the same; raycast.frag keeps them for
// the pixels that pass.

// (the ray basis and the slab test: lib/ray.glsl)
uniform vec3 u_rlo, u_rhi, u_blo, u_bhi;
uniform vec3 u_isp;
uniform float u_step;
uniform sampler2D u_proxy; // distance to the first non-below block
uniform sampler2D u_occ;   // distance to the nearest occluder face
uniform float u_occ_margin;

void main()
{
    vec3 d = pixel_dir();
    vec3 inv = 1.0 / dir_nonzero(d);
    float t_in = slab_entry(u_rlo, u_rhi, inv);
    float t_out = slab_exit(u_rlo, u_rhi, inv);
    float t0 = max(t_in, 0.0);
    // a ray that misses the region is raycast.frag's to leave (the proxy
    // drew no face there, so it is rejected already)
    if (!(t_out > t0))
        discard;
    float dt = u_step / length(d * u_isp);
    float tb_in = slab_entry(u_blo, u_bhi, inv);
    float tlim = texelFetch(u_occ, ivec2(gl_FragCoord.xy), 0).r + u_occ_margin + 3.0 * dt;
    float tpx = texelFetch(u_proxy, ivec2(gl_FragCoord.xy), 0).r;
    // raycast.frag leaves when tlim < tb_in, and (t_out capped at tlim)
    // when !(tpx - 2 dt < t_out); a pixel it marches keeps its depth
    if (!(tlim < tb_in) && tpx - 2.0 * dt < min(t_out, tlim))
        discard;
}
