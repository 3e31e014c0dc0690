// Inputs of a full-screen AO pass, set by aobench.methods.screen_pass.GLScreenMethod.
// G-buffer textures are bottom-first (GL's convention) and read with texelFetch. The upload
// (aobench.methods.api.gl_texture_data) stores view depth 0 on background texels and 0 for every
// non-finite value, so a texel is never NaN or infinite; `aob_is_background` tests a depth.
// The built-in shaders include this through prologue.glsl, which builds their pixel on it.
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

// The one background rule of every pass: a view depth that is not a finite positive number is no
// surface. Background is depth 0 in the texture (the G-buffer's convention, docs/cli.md,
// "Conventions": NaN in the arrays, 0 after the upload). A negative depth (a corrupt input, which
// the upload passes on) is background too, and so are NaN and infinity, which the upload already
// turns into 0 (a guard for a texture filled otherwise), as the oracles' `hit`
// (methods/screen_oracle.py) has it. A method may exclude more (ssao: depths beyond u_far).
bool aob_is_background(float view_depth) { return !(view_depth > 0.0) || isinf(view_depth); }

#include "view_position.glsl"
