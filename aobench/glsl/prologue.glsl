// The prologue every built-in screen-space shader starts from: the fragment's pixel (its texel,
// view depth, view-space point and unit normal) behind the one background rule, the AO radius
// projected to pixels, and the on-screen test and texel position of the samples taken around it.
// Includes screen_pass.glsl (the pass's uniforms, `aob_is_background`) and so view_position.glsl.
#include "screen_pass.glsl"

const float AOB_PI = 3.14159265358979323846;
const float AOB_HALF_PI = 1.57079632679489661923;
const float AOB_TWO_PI = 6.28318530717958647692;

// The unit normal, or the viewer-facing normal for a zero-length or non-finite one (corrupt texels).
vec3 aob_safe_normal(vec3 n) {
    float n2 = dot(n, n);
    return (n2 > 1e-12 && !isinf(n2)) ? n * inversesqrt(n2) : vec3(0.0, 0.0, 1.0);
}

// Whether a texel lies on the screen: a sample off it is open (nothing is known beyond the border).
bool aob_on_screen(ivec2 texel) {
    return all(greaterThanEqual(texel, ivec2(0))) && all(lessThan(texel, ivec2(u_resolution)));
}

// The view-space point a texel shows at view depth `view_depth`: on the ray through its centre.
vec3 aob_texel_position(ivec2 texel, float view_depth) {
    return aob_view_position(vec2(texel) + 0.5, view_depth);
}

#ifdef HAS_VIEW_DEPTH
// The fragment's own pixel.
struct AobPixel {
    ivec2 px;  // its texel (bottom-first, as gl_FragCoord)
    float z;   // its view depth: finite and > 0 where aob_pixel returns true
    vec3 p;    // the view-space point at its centre
    vec3 n;    // its unit normal, aob_safe_normal of the texel (a shader with the view_normal channel)
};

// The fragment's pixel, and whether it is a surface (not aob_is_background of its depth); main
// writes its background value and returns where it is not:
//     AobPixel pix;
//     if (!aob_pixel(pix)) { out_accessibility = 1.0; return; }  // the wrapper writes NaN there
// No early return in here: on llvmpipe (Mesa 22.3) one before the normal's fetch made alchemy and
// sao 7 to 10% slower than the same arithmetic written out in main (interleaved pairs, 512 x 384),
// and a background texel's p and n are harmless (0 and the viewer-facing fallback).
bool aob_pixel(out AobPixel pix) {
    pix.px = ivec2(gl_FragCoord.xy);
    pix.z = texelFetch(u_view_depth, pix.px, 0).r;
    pix.p = aob_texel_position(pix.px, pix.z);
#ifdef HAS_VIEW_NORMAL
    pix.n = aob_safe_normal(texelFetch(u_view_normal, pix.px, 0).xyz);
#endif
    return !aob_is_background(pix.z);
}
#endif

#if defined(RADIUS) && defined(MAX_RADIUS_PX)
// The AO radius R (the RADIUS parameter, scene units) projected to pixels at view depth
// `view_depth`, R_px = R * focal_px / z as in the HBAO paper (Bavoil, Sainz and Dimitrov 2008),
// clamped to the MAX_RADIUS_PX parameter.
float aob_radius_px(float view_depth) {
    return min(float(RADIUS) * u_focal_px / view_depth, float(MAX_RADIUS_PX));
}
#endif
