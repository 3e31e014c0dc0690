#version 430
// HBAO+ obscurance as NVIDIA's HBAO+ SDK defines it (methods/hbao_plus/__init__.py gives the estimator and
// cites the SDK's documentation: GFSDK_SSAO.h's GFSDK_SSAO_Parameters, the HBAO+ product page).
// DIRECTIONS, STEPS, RADIUS, BIAS, SMALL_SCALE_AO, LARGE_SCALE_AO, POWER_EXPONENT, MAX_RADIUS_PX,
// DEINTERLEAVE and SEED are #defines from the Python declaration; oracle.py repeats this arithmetic in
// NumPy. The inner loop has no branch: every sample is fetched and weighted, invalid ones by a select to 0.
#include "prologue.glsl"
#include "pcg3d.glsl"

const float HBAOP_INV_R2 = 1.0 / (float(RADIUS) * float(RADIUS));
#if defined(AOB_CPU_RASTERIZER) && AOB_CPU_RASTERIZER == 0
const int HBAOP_BATCH = 1;  // a GPU: one sample at a time, as hbao (docs/methods.md, "Shaders on llvmpipe and on a GPU")
#else
const int HBAOP_BATCH = STEPS < 32 ? STEPS : 32;  // samples fetched together (as hbao: llvmpipe erred past 32)
#endif
// The SDK's 4 steps of R / (4 + 1) span the nearest 4/5 of R; every step count spans the same.
const float HBAOP_SPAN = 0.8 / float(STEPS);
// A sample is small-scale while its step index plus jitter is below STEPS / 4: within the SDK's first step.
const float HBAOP_NEAR_STEPS = 0.25 * float(STEPS);
// Both scales divided by 1 - bias (a sample along the normal at the pixel counts 1) and by the sample count.
const float HBAOP_NORM = 1.0 / (float(DIRECTIONS * STEPS) * (1.0 - float(BIAS)));
const float HBAOP_NEAR_WEIGHT = float(SMALL_SCALE_AO) * HBAOP_NORM;
const float HBAOP_FAR_WEIGHT = float(LARGE_SCALE_AO) * HBAOP_NORM;

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    // A texel's view ray is ray_per_px * texel + ray_origin (its centre's unprojection folded into one
    // multiply-add, aobench/glsl/view_position.glsl), and its position zs * ray.
    vec2 ray_per_px = aob_view_ray_per_px();
    vec2 ray_origin = aob_view_ray(vec2(0.5)).xy;

    float radius_px = aob_radius_px(pix.z);
    float step_px = radius_px * HBAOP_SPAN;
#if DEINTERLEAVE
    vec3 h = aob_pcg3d_unit(uvec3(pix.px & 3, uint(SEED)));  // one layer per place in the 4x4 tile
#else
    vec3 h = aob_pcg3d_unit(uvec3(pix.px, uint(SEED)));
#endif
    ivec2 size = ivec2(u_resolution);
    float occlusion = 0.0;
    // A do-while, not a for, and each batch's fetches before its arithmetic: on llvmpipe a rolled for
    // loop runs its body once more with every lane off, and every vector value live across a texel
    // fetch (a function call) is stored and reloaded around it (docs/methods.md, "Loops on llvmpipe" and
    // "Fetches before arithmetic", as hbao).
    int k = 0;
    do {
        float theta = AOB_TWO_PI * (float(k) + h.x) / float(DIRECTIONS);
        vec2 dir = vec2(cos(theta), sin(theta));
        // the first sample at least 1 px out, so it is never the pixel's own texel
        float ray_px = 1.0 + h.y * step_px;
        for (int j0 = 0; j0 < STEPS; j0 += HBAOP_BATCH) {
            ivec2 texels[HBAOP_BATCH];
            float depth[HBAOP_BATCH];
            for (int i = 0; i < HBAOP_BATCH; ++i) {
                texels[i] = ivec2(floor(gl_FragCoord.xy + dir * ray_px));
                ray_px += step_px;
                depth[i] = texelFetch(u_view_depth, clamp(texels[i], ivec2(0), size - 1), 0).r;
            }
            for (int i = 0; i < HBAOP_BATCH && j0 + i < STEPS; ++i) {
                ivec2 texel = texels[i];
                float zs = depth[i];
                bool inside = aob_on_screen(texel);
                vec3 v = zs * vec3(vec2(texel) * ray_per_px + ray_origin, -1.0) - pix.p;
                float vv = dot(v, v);
                float a = clamp(dot(pix.n, v) * inversesqrt(max(vv, 1e-30)) - float(BIAS), 0.0, 1.0)
                    * clamp(1.0 - vv * HBAOP_INV_R2, 0.0, 1.0);
                float weight = (float(j0 + i) + h.y < HBAOP_NEAR_STEPS) ? HBAOP_NEAR_WEIGHT : HBAOP_FAR_WEIGHT;
                // off the screen or background: open (a select, not a branch)
                occlusion += (inside && !aob_is_background(zs)) ? weight * a : 0.0;
            }
        }
    } while (++k < DIRECTIONS);
    // the SDK's 1 - 2 O, then its PowerExponent (pow(1, p) is exactly 1: an open surface stays open)
    out_accessibility = pow(clamp(1.0 - 2.0 * occlusion, 0.0, 1.0), float(POWER_EXPONENT));
}
