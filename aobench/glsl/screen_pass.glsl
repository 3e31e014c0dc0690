// Inputs of a full-screen AO pass, set by aobench.methods.screen_pass.GLScreenMethod.
// G-buffer textures are bottom-first (GL's convention) and read with texelFetch; a
// background texel holds view depth 0 (never NaN), so `aob_is_background` tests for it.
uniform vec2 u_resolution;      // width, height in pixels
uniform vec2 u_tan_half_fov;    // tan(fov_x / 2), tan(fov_y / 2)
uniform float u_focal_px;       // pixels spanned by one view-space unit at depth 1
uniform float u_near;
uniform float u_far;
#ifdef HAS_VIEW_DEPTH
uniform sampler2D u_view_depth;  // R32F linear view depth (positive along -z)
#endif
#ifdef HAS_VIEW_NORMAL
uniform sampler2D u_view_normal; // RGB: unit view-space normal facing the camera
#endif
layout(location = 0) out float out_accessibility;

bool aob_is_background(float view_depth) { return !(view_depth > 0.0); }

#include "view_position.glsl"
