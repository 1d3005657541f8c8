// Headlight shading and the silhouette term (spec section 4; render.shade_segments).
// Expects: uniform vec4 u_shading (ambient, diffuse, specular, shininess),
// uniform float u_silhouette (power; the term applies only with SILHOUETTE defined).
// SHADING is defined unless the shading is the identity (ambient 1, rest 0).
void shade_segment(vec3 grad_mid, vec3 dir, inout vec3 rgb, inout float alpha)
{
    float len = length(grad_mid);
    float ndv = len > 0.0 ? min(abs(dot(grad_mid, dir)) / len, 1.0) : 0.0;
#ifdef SHADING
    rgb *= u_shading.x + u_shading.y * ndv + u_shading.z * pow(ndv, u_shading.w);
#endif
#ifdef SILHOUETTE
    float f = pow(1.0 - ndv, u_silhouette);
    rgb *= f;
    alpha *= f;
#endif
}
