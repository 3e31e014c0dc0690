#version 430
// ssao: naive screen-space AO (Mittring 2007; hemisphere form as in LearnOpenGL's "SSAO").
// SAMPLES, KERNEL, NOISE, RANGE_CHECK, TEXEL_PLANE, SSAO_NOISE_TILE and SSAO_MIN_TANGENT_LENGTH2 are #defines and
// the kernel, the noise tile, the radius and the bias uniforms, all from methods/ssao/__init__.py.
// methods/ssao/oracle.py mirrors this file line by line; change both together.
#include "prologue.glsl"

uniform float u_ssao_radius;                                  // R, scene units
uniform float u_ssao_bias;                                    // depth bias, scene units
uniform vec3 u_ssao_kernel[SAMPLES];                          // points in the unit (hemi)sphere
uniform vec3 u_ssao_noise[SSAO_NOISE_TILE * SSAO_NOISE_TILE]; // unit vectors in the view xy plane

// Geometry the rasterizer can have drawn: not background (aob_is_background, the rule of every
// pass) and, this method's own addition (methods/ssao/__init__.py, "Robustness"), not beyond the
// far plane either.
bool ssao_valid_depth(float view_depth) { return !aob_is_background(view_depth) && view_depth <= u_far; }

// Unit normal, or the view direction when the G-buffer's is zero, not finite or overflows: this
// method's own rule, which its oracle mirrors (aob_safe_normal of the prologue also normalises a
// finite square length of 1e30 or more; aobench's G-buffer normals are unit, where both agree).
vec3 ssao_normal(vec3 n) {
    float len2 = dot(n, n);
    return len2 > 1e-12 && len2 < 1e30 ? n * inversesqrt(len2) : vec3(0.0, 0.0, 1.0);
}

// Tangent of the TBN frame: the noise vector r minus its part along n (Gram-Schmidt); when r is
// nearly along n, r turned by 90 degrees in the xy plane, whose tangent part is then long.
vec3 ssao_tangent(vec3 n, vec3 r) {
    vec3 t = r - n * dot(r, n);
    if (dot(t, t) < SSAO_MIN_TANGENT_LENGTH2) {
        vec3 r90 = vec3(-r.y, r.x, 0.0);
        t = r90 - n * dot(r90, n);
    }
    return t * inversesqrt(dot(t, t));
}

// Depth of the surface a sample's texel shows, along the sample's own ray (docs/methods.md, "ssao"). The texel
// stores its surface's depth at its centre, up to half a pixel from where the sample projects; on a
// plane seen at an angle that is a depth step of z / focal_px times the slope, which exceeds any bias
// tied to R once R spans about a pixel, or at grazing angles, and P's own plane then occludes samples
// above it. So the texel's point Q is extended along the plane through Q with P's normal n to the
// ray d = s / s_depth (d.z = -1): depth (n . Q) / (n . d), exact wherever Q lies on P's plane. It only
// ever clears an occlusion (the larger of the two depths): for a texel of another surface, P's plane
// is a guess, and where d nearly grazes it (n . d near 0) the guess is unbounded. A depth <= 0 means d
// meets that plane nowhere in front of the camera: the texel's centre ray and d lie on either side of
// the plane's vanishing line (a grazing plane's last row of texels), so nothing on the plane is in
// front of the sample, which reads s_depth, never occluded. A NaN (0 / 0) keeps the stored depth.
float ssao_surface_depth(vec3 n, vec3 s, float s_depth, ivec2 texel, float z_occluder) {
#if TEXEL_PLANE
    vec3 q = aob_texel_position(texel, z_occluder);
    float t = dot(n, q) / (dot(n.xy, s.xy) / s_depth - n.z);
    return t > 0.0 ? max(t, z_occluder) : (t <= 0.0 ? s_depth : z_occluder);
#else
    return z_occluder;
#endif
}

void main() {
    AobPixel pix;
    if (!aob_pixel(pix) || !ssao_valid_depth(pix.z)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    vec3 n = ssao_normal(texelFetch(u_view_normal, pix.px, 0).xyz);  // not pix.n: the rule above
    vec3 r = u_ssao_noise[(pix.px.y % SSAO_NOISE_TILE) * SSAO_NOISE_TILE + pix.px.x % SSAO_NOISE_TILE];
    vec3 t = ssao_tangent(n, r);
    vec3 b = cross(n, t);

    float occlusion = 0.0;
    for (int i = 0; i < SAMPLES; ++i) {
        vec3 k = u_ssao_kernel[i];
        vec3 s = pix.p + (t * k.x + b * k.y + n * k.z) * u_ssao_radius;
        float s_depth = -s.z;
        if (!(s_depth > 0.0)) continue;  // behind the camera (or not finite)
        vec2 ndc = s.xy / (s_depth * u_tan_half_fov);
        vec2 frag = (ndc * 0.5 + 0.5) * u_resolution;
        // Off-screen, or not finite (a NaN fails every comparison): open.
        if (!(all(greaterThanEqual(frag, vec2(0.0))) && all(lessThan(frag, u_resolution)))) continue;
        ivec2 texel = ivec2(frag);  // frag >= 0: int() is floor
        float z_occluder = texelFetch(u_view_depth, texel, 0).r;
        if (!ssao_valid_depth(z_occluder)) continue;
        if (!(ssao_surface_depth(n, s, s_depth, texel, z_occluder) < s_depth - u_ssao_bias)) continue;
        float weight = 1.0;
#if RANGE_CHECK
        // smoothstep(0, 1, R / dz) without the division by zero: the ratio is >= 1 (weight 1)
        // exactly when dz <= R.
        float dz = abs(pix.z - z_occluder);
        float ratio = dz > u_ssao_radius ? u_ssao_radius / dz : 1.0;
        weight = ratio * ratio * (3.0 - 2.0 * ratio);
#endif
        occlusion += weight;
    }
    // Each weight is in [0, 1], so the exact value is in [0, 1]; the clamp only absorbs rounding
    // (a smoothstep a few ulps above 1, or the division done as a multiply by a rounded 1/SAMPLES).
    out_accessibility = clamp(1.0 - occlusion / float(SAMPLES), 0.0, 1.0);
}
