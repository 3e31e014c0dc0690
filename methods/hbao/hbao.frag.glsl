#version 430
// Horizon-based ambient occlusion: Bavoil, Sainz and Dimitrov, "Image-Space Horizon-Based
// Ambient Occlusion", NVIDIA 2008 (the HBAO paper (Bavoil, Sainz and Dimitrov 2008)). DIRECTIONS, STEPS, RADIUS, MAX_RADIUS_PX,
// TANGENT_BIAS, ATTENUATION, FALLOFF, JITTER, SEED and SNAP_TEXELS are #defines injected from
// the Python declaration (methods/hbao/__init__.py), as is TANGENT; oracle.py repeats this arithmetic in NumPy.
#include "prologue.glsl"
#include "pcg3d.glsl"
#include "jitter.glsl"
#include "march.glsl"

const float HBAO_COS_BIAS = cos(float(TANGENT_BIAS));
const float HBAO_SIN_BIAS = sin(float(TANGENT_BIAS));
const float HBAO_INV_RADIUS = 1.0 / float(RADIUS);  // hoisted: a multiply per sample, not a divide
// A sample raises the horizon only if its sin(elevation) exceeds the horizon's by more than this.
// Samples on one plane have the same elevation up to the rounding of reconstructed positions (up
// to about 1e-5 for samples a pixel apart), and without a margin rounding would pick which of them
// is the horizon point, whose distance sets W in the `horizon` attenuation. Rises add up until
// they pass the margin, so at most 1e-4 of a direction's sin h is lost.
const float HBAO_RISE_EPSILON = 1e-4;
#if defined(AOB_CPU_RASTERIZER) && AOB_CPU_RASTERIZER == 0
// A GPU: one sample at a time, fetched where it is used; its compiler schedules the loads and hides
// their latency, and no batch fetches texels past STEPS (docs/methods.md, "Shaders on llvmpipe and on a GPU").
const int HBAO_BATCH = 1;
#else
const int HBAO_BATCH = STEPS < 32 ? STEPS : 32;  // llvmpipe: samples fetched together (main)
#endif

// W(r) of the AO definition (docs/definition.md, "The AO definition and the ground truth"); the caller guarantees r < RADIUS.
float hbao_falloff(float r) {
#if FALLOFF == FALLOFF_NONE
    return 1.0;
#elif FALLOFF == FALLOFF_LINEAR
    return 1.0 - r * HBAO_INV_RADIUS;
#else
    float x = r * HBAO_INV_RADIUS;
    return 1.0 - x * x;
#endif
}

// Angles are elevations above the image plane, towards the viewer: the paper takes V = -e_z of
// its left-handed view space, elevation atan(-D.z / |D.xy|); in GL's right-handed view space the
// viewer is at +z. Only their sines are needed (sin h - sin t), and sin(elevation) = D.z / |D|,
// which is monotonic in the elevation, so horizons are compared and accumulated as sines: no atan
// or sin per sample.

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    vec3 ray0 = aob_view_ray(gl_FragCoord.xy);
    vec2 ray_per_px = aob_view_ray_per_px();
    float radius_px = aob_radius_px(pix.z);
    float step_px = radius_px / float(STEPS);
    vec2 jitter = aob_jitter(pix.px);

    ivec2 size = ivec2(u_resolution);
    float occlusion = 0.0;
    // A do-while, not a for: llvmpipe runs a loop that NIR leaves rolled (this one is too large to
    // unroll) under lane masks, and a for loop's exit test at the top lets one more pass run the whole
    // body, fetches included, with every lane off; the test at the end stops after the last pass
    // (docs/methods.md, "Loops on llvmpipe").
    int k = 0;
    do {
        float theta = AOB_TWO_PI * (float(k) + jitter.x) / float(DIRECTIONS);
        vec2 dir = vec2(cos(theta), sin(theta));
#if SNAP_TEXELS
        // Snap the step, not each sample (as NVIDIA's HBAO sample does): every sample is a texel
        // centre on one line through the pixel, so each reconstructed position matches its texel
        // and the samples of a plane lie exactly on its tangent line. The step jitter scales the
        // step by [0.5, 1.5) before snapping, which keeps the samples on that line.
        vec2 step_vec = floor(dir * (step_px * (0.5 + jitter.y)) + 0.5);
        if (step_vec == vec2(0.0)) step_vec = floor(dir + 0.5);
#endif
#if SNAP_TEXELS
        // the slice's normal below is scaled by |step_vec|, which the tangent's sine and cosine
        // (ratios of its components) do not see: no normalize
        vec2 march = step_vec;
        vec2 ray_step = step_vec * ray_per_px;
        float steps_inside = aob_steps_on_screen(pix.px, step_vec, size).x;
#else
        vec2 march = dir;
        vec2 ray_step = dir * (step_px * ray_per_px);
#endif
        // the samples' offsets from p in the slice's frame (aobench/glsl/march.glsl)
        AobMarchFrame frame = aob_march_frame(ray0.xy, ray_step);
        // Tangent in the slice: t = n x s, s the normal of the slice plane. The seed report's
        // s = (sin theta, -cos theta, 0) is the slice of an orthographic camera; the samples of a
        // perspective camera lie in the plane through the eye spanned by p and (march, 0), whose
        // normal is p x (march, 0) / -p.z = (sin, -cos, (p.x sin - p.y cos) / z) of the march angle.
#if TANGENT == TANGENT_PERSPECTIVE
        vec3 slice_normal = vec3(march.y, -march.x, ray0.x * march.y - ray0.y * march.x);  // p.xy / z = ray0.xy
#else
        vec3 slice_normal = vec3(march.y, -march.x, 0.0);
#endif
        vec3 tangent = cross(pix.n, slice_normal);
        // sin(t + bias) from sin t = T.z / |T| and cos t = |T.xy| / |T| (t in [-pi/2, pi/2])
        float inv_tangent_length = inversesqrt(max(dot(tangent, tangent), 1e-30));
        float sin_t = tangent.z * inv_tangent_length, cos_t = length(tangent.xy) * inv_tangent_length;
        float sin_tangent = min(sin_t * HBAO_COS_BIAS + cos_t * HBAO_SIN_BIAS, 1.0);
        float sin_horizon = sin_tangent;
        float direction_occlusion = 0.0;
        float horizon_weight = 0.0;
        bool marching = true;
        // All of a batch's fetches first, then its arithmetic: llvmpipe calls a function for each
        // texel fetch, and every vector value live across a call is stored and reloaded around it
        // (docs/methods.md, "Fetches before arithmetic"). Batches of at most HBAO_BATCH: llvmpipe (Mesa 22.3) computed
        // wrong horizons from an array of more than 32 fetches in this loop.
        for (int j0 = 0; j0 < STEPS; j0 += HBAO_BATCH) {
        float depth[HBAO_BATCH];
#if !SNAP_TEXELS
        bool inside[HBAO_BATCH];
#endif
        for (int i = 0; i < HBAO_BATCH; ++i) {
            int j = min(j0 + i, STEPS - 1);
#if SNAP_TEXELS
            ivec2 texel = ivec2(floor(gl_FragCoord.xy + step_vec * float(j + 1)));
#else
            ivec2 texel = ivec2(floor(gl_FragCoord.xy + dir * (step_px * (float(j) + 0.5 + jitter.y))));
            inside[i] = aob_on_screen(texel);
#endif
            depth[i] = texelFetch(u_view_depth, clamp(texel, ivec2(0), size - 1), 0).r;
        }
        for (int i = 0; i < HBAO_BATCH && j0 + i < STEPS; ++i) {
            int j = j0 + i;
            // Branch-light: every step is fetched and decided by masks and selects, so the loop has
            // no data-dependent exit (a uniform trip count is what a SIMD rasterizer such as
            // llvmpipe runs fastest). Samples that leave the screen end the march (nothing is
            // known beyond the border): `marching` stays false from there on.
#if SNAP_TEXELS
            marching = float(j + 1) <= steps_inside;
            float t = float(j + 1);
#else
            // samples on the exact line, depth from the texel they fall in: the mismatch that
            // snapping removes (the paper's argument for it)
            float t = float(j) + 0.5 + jitter.y;
            marching = marching && inside[i];
#endif
            float zs = depth[i];
            float dz = pix.z - zs;  // d.z
            float d_along = aob_march_along(frame, pix.z, zs, t);
            float r2 = d_along * d_along + frame.cross_scale * (dz * dz);
            float inv_r = inversesqrt(r2);
            float r = r2 * inv_r;
            float s = dz * inv_r;
            // Background is skipped and only occluders within R count. zs > 0 is all of the background
            // rule (aob_is_background) that needs testing: an infinite or NaN depth makes r infinite or
            // NaN, and so does r2 = 0 (r = 0 * inf), and either fails r < R, so a select never reads
            // the NaN of s.
            float rise = s - sin_horizon;
            bool rises = marching && zs > 0.0 && r < float(RADIUS) && rise > HBAO_RISE_EPSILON;
#if ATTENUATION == ATTENUATION_PER_SAMPLE
            // the paper's variant: W(r_i) (sin h_i - sin h_{i-1}) each time the horizon rises
            direction_occlusion += rises ? hbao_falloff(r) * rise : 0.0;
#else
            horizon_weight = rises ? hbao_falloff(r) : horizon_weight;
#endif
            sin_horizon = rises ? s : sin_horizon;
        }
        }
#if ATTENUATION == ATTENUATION_HORIZON
        // the seed report's variant: W of the final horizon point only
        direction_occlusion = horizon_weight * (sin_horizon - sin_tangent);
#endif
        occlusion += direction_occlusion;
    } while (++k < DIRECTIONS);
    // Opposite directions have opposite tangent elevations, so with an even number of
    // directions the sum never exceeds DIRECTIONS; with an odd number it can, slightly: clamp.
    out_accessibility = clamp(1.0 - occlusion / float(DIRECTIONS), 0.0, 1.0);
}
