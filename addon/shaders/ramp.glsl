// Colour weights of a unit-length ray part with linear extinction
// (bivar/core/ramp.py):
//     F(a, b) = int_0^1 (1 - x) exp(-phi(x)) dx,  B(a, b) = int_0^1 x exp(-phi(x)) dx,
//     phi(x) = a x + (b - a) x^2 / 2,   a, b >= 0 (optical thickness at the ends).
// Looked up in a 2D float table (addon/lut/ramp.npy, built by bivar.core.tables.build_ramp) with one bilinear
// fetch, or (FB_MANUAL_LERP) interpolated by hand from texelFetch so that the
// result does not depend on the GPU's fixed-point filtering weights.
//
// Table layout: FB_N x FB_N texels, texel (i, j) = (x: a axis, y: b axis) at
//     u_i = i/(FB_N-1),  a = FB_K ((1 - u)^-2 - 1)   (u = 1 - (1 + a/FB_K)^-1/2)
// holding the scaled values
//     TF = F (a + sqrt(1 + b)),   TB = B (1 + b + a^2)
// which stay O(1) over the whole quadrant (F ~ 1/a, sqrt(pi/2b); B ~ 1/a^2, 1/b),
// so the interpolation error is relative, not absolute.
//
// Expects from the interface: sampler2D fb_table; defines FB_N, FB_K.
// Compiled only with NEEDS_FB_TABLE (the backend builds and binds the table
// only for programs that use it).
#ifdef NEEDS_FB_TABLE

float fb_coord(float x)
{
    return 1.0 - inversesqrt(1.0 + x * (1.0 / float(FB_K)));
}

vec2 ramp_weights(float a, float b)
{
    vec2 p = vec2(fb_coord(a), fb_coord(b)) * float(FB_N - 1);
#ifdef FB_MANUAL_LERP
    // Four texelFetch and float weights: exact bilinear on any GPU, but on
    // llvmpipe about 4x the cost of one filtered fetch.
    vec2 c = min(floor(p), vec2(float(FB_N - 2)));
    vec2 f = p - c;
    ivec2 i = ivec2(c);
    vec2 t00 = texelFetch(fb_table, i, 0).rg;
    vec2 t10 = texelFetch(fb_table, i + ivec2(1, 0), 0).rg;
    vec2 t01 = texelFetch(fb_table, i + ivec2(0, 1), 0).rg;
    vec2 t11 = texelFetch(fb_table, i + ivec2(1, 1), 0).rg;
    vec2 t = mix(mix(t00, t10, f.x), mix(t01, t11, f.x), f.y);
#else
    // One bilinear fetch (the sampler must filter LINEAR, clamp to edge):
    // texel centres at (i + 1/2)/FB_N. Hardware with 8-bit filter weights
    // adds up to 1/512 of one texel step (~2e-6 relative here).
    vec2 t = texture(fb_table, (p + 0.5) * (1.0 / float(FB_N))).rg;
#endif
    // a or b infinite: the scaled value is finite, the weight 0.
    return vec2(t.x / (a + sqrt(1.0 + b)), t.y / (1.0 + b + a * a));
}
#endif // NEEDS_FB_TABLE
