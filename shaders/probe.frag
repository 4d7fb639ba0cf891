// Debug stage: evaluates the fast 8-fetch filter (value, gradient, Hessian
// in voxel units) at the points of u_pts (voxel coordinates of the whole
// volume), one per pixel, so tests can compare it with the 64-tap sum.

uniform sampler2D u_pts; // RGBA32F, point i at texel (i, 0)
uniform vec3 u_dlo;
uniform int u_trilinear;

layout(location = 0) out uvec4 o_vg;
layout(location = 1) out uvec4 o_h0;
layout(location = 2) out uvec4 o_h1;

void main()
{
    vec3 v = texelFetch(u_pts, ivec2(int(gl_FragCoord.x), 0), 0).xyz;
    vec3 q = v - u_dlo;
    vec3 g;
    mat3 H;
    float f = u_trilinear != 0 ? rtp_linear(q) : rtp_cubic(q);
    rtp_cubic_deriv(q, true, g, H);
    o_vg = floatBitsToUint(vec4(f, g));
    o_h0 = floatBitsToUint(vec4(H[0][0], H[1][1], H[2][2], H[0][1]));
    o_h1 = floatBitsToUint(vec4(H[0][2], H[1][2], 0.0, 0.0));
}
