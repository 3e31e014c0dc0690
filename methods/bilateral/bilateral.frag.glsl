#version 430
// bilateral: the cross-bilateral blur of the HBAO paper (Bavoil, Sainz and Dimitrov 2008): a
// Gaussian of RADIUS taps each side along DIRECTION (0: x, 1: y; the wrapper draws both), each
// tap also weighted by exp(-(SHARPNESS * dz / z)^2) of its relative view-depth difference, so
// the blur does not cross depth edges. Background taps and taps off the screen are skipped.
// methods/bilateral/oracle.py mirrors this file; change both together.
#include "prologue.glsl"

uniform sampler2D u_source;  // the upstream accessibility, bottom-first

void main() {
    AobPixel pix;
    bool surface = aob_pixel(pix);
    float a0 = texelFetch(u_source, pix.px, 0).r;
    if (!surface) {
        out_accessibility = a0;  // the wrapper writes NaN on background pixels
        return;
    }
    ivec2 axis = DIRECTION == 0 ? ivec2(1, 0) : ivec2(0, 1);
    float sigma = (float(RADIUS) + 1.0) * 0.5;
    float spatial = 1.0 / (2.0 * sigma * sigma);
    float sum = a0;
    float weights = 1.0;
    for (int i = 1; i <= RADIUS; ++i) {
        for (int side = -1; side <= 1; side += 2) {
            ivec2 q = pix.px + axis * (i * side);
            if (!aob_on_screen(q)) continue;
            float z = texelFetch(u_view_depth, q, 0).r;
            if (aob_is_background(z)) continue;
            float d = (z - pix.z) / pix.z * float(SHARPNESS);
            float w = exp(-float(i * i) * spatial - d * d);
            sum += w * texelFetch(u_source, q, 0).r;
            weights += w;
        }
    }
    out_accessibility = sum / weights;
}
