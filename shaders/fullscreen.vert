// One triangle covering the viewport; the fragment stage computes each
// pixel's ray from gl_FragCoord (docs/CONVENTIONS.md), so no attributes.
// At depth 1 (the far plane, not clipped): with the proxy, the depth test
// GREATER passes only where the proxy pass wrote a face (depth < 1).
void main()
{
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 1.0, 1.0);
}
