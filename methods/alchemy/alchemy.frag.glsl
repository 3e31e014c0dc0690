#version 430
// Alchemy AO (McGuire, Osman, Bukowski and Hennessy 2011; methods/alchemy/__init__.py gives the
// estimator). SAMPLES, RADIUS, BETA, EPSILON, SIGMA, K, MAX_RADIUS_PX and SEED are #defines from the
// Python declaration; oracle.py repeats this arithmetic in NumPy. The sample loop has no branch.
#include "prologue.glsl"
#include "pcg3d.glsl"

const float ALCHEMY_GOLDEN_ANGLE = 2.39996322972865332223;  // pi (3 - sqrt 5): Vogel's spiral
const float ALCHEMY_INV_R = 1.0 / float(RADIUS);

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    float radius_px = aob_radius_px(pix.z);
    float rotation = AOB_TWO_PI * aob_pcg3d_unit(uvec3(pix.px, uint(SEED))).x;
    // z_C beta in units of R: z_C = -z
    float bias = -pix.z * ALCHEMY_INV_R * float(BETA);
    ivec2 size = ivec2(u_resolution);
    float sum = 0.0;
    for (int i = 0; i < SAMPLES; ++i) {
        float rho = radius_px * sqrt((float(i) + 0.5) / float(SAMPLES));
        float theta = float(i) * ALCHEMY_GOLDEN_ANGLE + rotation;
        ivec2 texel = ivec2(floor(gl_FragCoord.xy + rho * vec2(cos(theta), sin(theta))));
        bool inside = aob_on_screen(texel);
        float zq = texelFetch(u_view_depth, clamp(texel, ivec2(0), size - 1), 0).r;
        vec3 v = (aob_texel_position(texel, zq) - pix.p) * ALCHEMY_INV_R;
        float vv = dot(v, v);
        float term = max(0.0, dot(v, pix.n) + bias) / (vv + float(EPSILON));
        // off the screen, background, or outside the ball of radius R: open (a select, not a branch)
        sum += (inside && !aob_is_background(zq) && vv <= 1.0) ? term : 0.0;
    }
    float a = max(0.0, 1.0 - (2.0 * float(SIGMA) / float(SAMPLES)) * sum);
    out_accessibility = clamp(pow(a, float(K)), 0.0, 1.0);
}
