#version 430
// HBAO+-style obscurance (NVIDIA's HBAO+; methods/hbao_plus/__init__.py gives the estimator).
// DIRECTIONS, STEPS, RADIUS, BIAS, INTENSITY, MAX_RADIUS_PX, DEINTERLEAVE and SEED are #defines from the
// Python declaration; oracle.py repeats this arithmetic in NumPy. The inner loop has no branch:
// every sample is fetched and weighted, invalid ones by a select to 0.
#include "prologue.glsl"
#include "pcg3d.glsl"

const float HBAOP_INV_R2 = 1.0 / (float(RADIUS) * float(RADIUS));
// a sample along the normal at the pixel counts 1: the largest clamp(N.V - bias) is 1 - bias
const int HBAOP_BATCH = STEPS < 32 ? STEPS : 32;  // samples fetched together (as hbao: llvmpipe erred past 32)
const float HBAOP_SCALE = float(INTENSITY) / (float(DIRECTIONS * STEPS) * (1.0 - float(BIAS)));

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
    float step_px = radius_px / float(STEPS + 1);
#if DEINTERLEAVE
    vec3 h = aob_pcg3d_unit(uvec3(pix.px & 3, uint(SEED)));  // one layer per place in the 4x4 tile
#else
    vec3 h = aob_pcg3d_unit(uvec3(pix.px, uint(SEED)));
#endif
    ivec2 size = ivec2(u_resolution);
    float occlusion = 0.0;
    // A do-while, not a for, and each batch's fetches before its arithmetic: on llvmpipe a rolled for
    // loop runs its body once more with every lane off, and every vector value live across a texel
    // fetch (a function call) is stored and reloaded around it (README "Built-in methods", as hbao).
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
                // off the screen or background: open (a select, not a branch)
                occlusion += (inside && !aob_is_background(zs)) ? a : 0.0;
            }
        }
    } while (++k < DIRECTIONS);
    out_accessibility = clamp(1.0 - occlusion * HBAOP_SCALE, 0.0, 1.0);
}
