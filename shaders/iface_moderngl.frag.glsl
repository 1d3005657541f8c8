// moderngl interface of the fragment stage: uniforms, flat inputs, output.
uniform vec2 u_viewport;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec4 u_proj;
uniform float u_unit;
uniform vec4 u_shading;
uniform float u_silhouette;
#if defined(MODE_ANALYTIC) || defined(MODE_APPROX)
uniform vec4 u_wcolor[N_WIDGETS];
uniform vec4 u_wregion[N_WIDGETS];
uniform vec4 u_wparam[N_WIDGETS];
#endif
#ifdef MODE_APPROX
uniform int u_n_parts;
#endif
#ifdef MODE_1D
uniform float u_knot_s[N_KNOTS];
uniform vec4 u_knot_rgba[N_KNOTS];
#endif
#ifdef NEEDS_FB_TABLE
uniform sampler2D fb_table;
#endif
#ifdef SCENE_DEPTH_CLIP
uniform sampler2D scene_depth;   // the host scene's window depth (Blender's viewport)
uniform vec4 u_clip_z;
uniform vec4 u_clip_w;
#endif

#ifdef WIDGET_MASK
flat in int v_mask;
#endif
flat in vec4 v_p0;
flat in vec4 v_p1;
flat in vec4 v_p2;
flat in vec4 v_p3;
flat in vec4 v_s;
flat in vec4 v_g;
flat in vec4 v_nx;
flat in vec4 v_ny;
flat in vec4 v_nz;
flat in vec3 v_anchor;   // the cell's vertex P0, relative to the eye

out vec4 frag_color;
