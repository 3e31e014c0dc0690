#version 430
// edge_aware: a depth-edge-aware spatial filter in the spirit of XeGTAO's denoiser (Intel 2021):
// a binomial kernel of KERNEL_RADIUS (1: 3x3 [1 2 1], 2: 5x5 [1 4 6 4 1]) whose taps are also
// weighted by clamp(1 - |dz / z| / EDGE_THRESHOLD, 0, 1), so a tap across a relative depth jump of
// EDGE_THRESHOLD or more has weight 0. The wrapper draws it ITERATIONS times.
// methods/edge_aware/oracle.py mirrors this file; change both together.
#include "prologue.glsl"

uniform sampler2D u_source;  // the upstream accessibility, bottom-first

float binomial(int i) {
#if KERNEL_RADIUS == 1
    return i == 0 ? 2.0 : 1.0;
#else
    return i == 0 ? 6.0 : (abs(i) == 1 ? 4.0 : 1.0);
#endif
}

void main() {
    AobPixel pix;
    if (!aob_pixel(pix)) {
        out_accessibility = texelFetch(u_source, pix.px, 0).r;  // NaN is written by the wrapper
        return;
    }
    float sum = 0.0;
    float weights = 0.0;
    for (int dy = -KERNEL_RADIUS; dy <= KERNEL_RADIUS; ++dy) {
        for (int dx = -KERNEL_RADIUS; dx <= KERNEL_RADIUS; ++dx) {
            ivec2 q = pix.px + ivec2(dx, dy);
            if (!aob_on_screen(q)) continue;
            float z = texelFetch(u_view_depth, q, 0).r;
            if (aob_is_background(z)) continue;
            float edge = clamp(1.0 - abs(z - pix.z) / pix.z / float(EDGE_THRESHOLD), 0.0, 1.0);
            float w = binomial(dx) * binomial(dy) * edge;
            sum += w * texelFetch(u_source, q, 0).r;
            weights += w;
        }
    }
    out_accessibility = sum / weights;  // the centre tap has weight > 0
}
