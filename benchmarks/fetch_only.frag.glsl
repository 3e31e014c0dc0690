#version 430
// The memory-bound floor of HBAO 8 x 8: the same number of depth fetches (the pixel, its normal,
// then 64 samples at the offsets of HBAO's snapped steps, u_offsets) and nothing else.
#include "screen_pass.glsl"

uniform ivec2 u_offsets[FETCHES];

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float sum = texelFetch(u_view_depth, px, 0).r + texelFetch(u_view_normal, px, 0).x;
    ivec2 size = ivec2(u_resolution) - 1;
    for (int i = 0; i < FETCHES; ++i) {
        sum += texelFetch(u_view_depth, clamp(px + u_offsets[i], ivec2(0), size), 0).r;
    }
    out_accessibility = sum > -1.0 ? 1.0 : 0.0;  // keeps every fetch alive
}
