#version 430
// SAO (McGuire, Mara and Luebke 2012; methods/sao/__init__.py gives the estimator, the spiral and
// the MIP chain). SAMPLES, TURNS, RADIUS, BETA, EPSILON, SIGMA, K, MAX_RADIUS_PX, SEED, SAO_LOG_Q
// and SAO_MAX_MIP_LEVEL are #defines from the Python module; oracle.py repeats this arithmetic in
// NumPy. The sample loop has no data-dependent branch.
#include "prologue.glsl"
#include "pcg3d.glsl"

uniform sampler2D u_sao_depth_mips;  // the rotated-grid chain of the view depth, levels 0..SAO_MAX_MIP_LEVEL

const float SAO_INV_R = 1.0 / float(RADIUS);

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = 1.0;  // the wrapper writes NaN on background pixels
        return;
    }
    float radius_px = aob_radius_px(pix.z);
    float phi = AOB_TWO_PI * aob_pcg3d_unit(uvec3(pix.px, uint(SEED))).x;
    ivec2 size = ivec2(u_resolution);
    float sum = 0.0;
    for (int i = 0; i < SAMPLES; ++i) {
        float alpha = (float(i) + 0.5) / float(SAMPLES);
        float h = alpha * radius_px;
        float theta = AOB_TWO_PI * alpha * float(TURNS) + phi;
        ivec2 q = ivec2(floor(gl_FragCoord.xy + h * vec2(cos(theta), sin(theta))));
        bool inside = aob_on_screen(q);
        // level floor(log2 h) - log2 q' (findMSB of 0 is -1: level 0 for h < 1)
        int level = clamp(findMSB(int(h)) - SAO_LOG_Q, 0, SAO_MAX_MIP_LEVEL);
        ivec2 t = clamp(q >> level, ivec2(0), max(size >> level, 1) - 1);
        float zq = texelFetch(u_sao_depth_mips, t, level).r;
        // the full-resolution pixel this texel came from, down the rotated grid
        for (int m = level; m > 0; --m) {
            t = min(2 * t + ivec2((t.y & 1) ^ 1, (t.x & 1) ^ 1), max(size >> (m - 1), 1) - 1);
        }
        vec3 v = (aob_texel_position(t, zq) - pix.p) * SAO_INV_R;
        float vv = dot(v, v);
        float f = max(0.0, 1.0 - vv);
        float term = f * f * f * max(0.0, (dot(v, pix.n) - float(BETA)) / (vv + float(EPSILON)));
        sum += (inside && !aob_is_background(zq)) ? term : 0.0;  // off screen or background: open
    }
    float a = max(0.0, 1.0 - (5.0 * float(SIGMA) / float(SAMPLES)) * sum);
    out_accessibility = clamp(pow(a, float(K)), 0.0, 1.0);
}
