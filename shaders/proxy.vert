// Faces of a block grid, one quad per exposed face decoded from u_quads
// ((block << 3) | face), each clipped to u_vrlo..u_vrhi and widened by u_eps
// voxels. Two passes draw them: the proxy (seed 2.1.1's rasterized entry on
// the skip grid: non-below blocks, widened to cover ray rounding, no clip)
// and the occluder (raycaster/README.md, "Occlusion": blocks of the loader's
// coarse grid wholly above the isovalue, clipped to the region and inset,
// u_eps < 0, so a pixel whose ray meets the quad passes through the block
// with room for a sample on each side).
uniform usampler2D u_quads;
uniform mat4 u_proj;  // world -> clip, the pixel grid of the ray caster
uniform ivec3 u_gdim;         // blocks per axis
uniform float u_block;
uniform float u_eps;          // widening (voxels); < 0: an inset
uniform vec3 u_vrlo, u_vrhi;  // clip box (grid voxels; +-1e30: none)
uniform vec3 u_dlo, u_sp;     // grid origin (voxels), spacing

out vec3 v_pos;

void main()
{
    // indexed: four corners a face, (0,0) (1,0) (1,1) (0,1), two triangles
    // 0 1 2 and 0 2 3 (raycaster/proxy.c), so each corner is shaded once
    int q = gl_VertexID >> 2, c = gl_VertexID & 3;
    uint code = texelFetch(u_quads, ivec2(q & 4095, q >> 12), 0).r;
    int face = int(code & 7u), bi = int(code >> 3u);
    ivec3 b = ivec3(bi % u_gdim.x, (bi / u_gdim.x) % u_gdim.y,
                    bi / (u_gdim.x * u_gdim.y));
    int axis = face >> 1;
    vec3 lo = max(vec3(b) * u_block, u_vrlo) - u_eps;
    vec3 hi = min(vec3(b + 1) * u_block, u_vrhi) + u_eps;
    bool s = c == 1 || c == 2, t = c >= 2;
    // one winding seen from outside the block: back faces are culled
    if ((face & 1) == 0) {
        bool w = s;
        s = t;
        t = w;
    }
    vec3 p;
    int a1 = axis == 2 ? 0 : axis + 1, a2 = axis == 0 ? 2 : axis - 1;
    p[axis] = (face & 1) != 0 ? hi[axis] : lo[axis];
    p[a1] = s ? hi[a1] : lo[a1];
    p[a2] = t ? hi[a2] : lo[a2];
    v_pos = (p + u_dlo) * u_sp;
    gl_Position = u_proj * vec4(v_pos, 1.0);
}
