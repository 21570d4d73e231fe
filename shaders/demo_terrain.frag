#version 330 compatibility
// osgclouds, the demo: the terrain's fragment shader.
// Lambert under the sun (times the clouds' shadow when DEMO_SHADOWS), the sky's light, and
// distance haze when DEMO_HAZE: the air of the clouds' own aerial perspective (the kit's
// cloudsHazeDepth, the same density and scale height), mixed toward the haze colour by
// 1 - exp(-its optical depth), Koschmieder's 2 % contrast at the visibility along the ground.

#pragma import_defines(DEMO_SHADOWS, DEMO_HAZE)
#pragma include clouds_optics.glsl
in vec3 v_world;
in vec3 v_normal;
in vec3 v_color;
in float v_distance;
in float v_eyeZ;
uniform vec3 u_sunDirection;
uniform vec3 u_sunColor;
uniform vec3 u_skyColor;
uniform vec3 u_hazeColor;
uniform float u_hazeDensity;
uniform float u_hazeInvScaleHeight;
float cloudsShadow(vec3 worldPos);
void main()
{
    float lambert = max(dot(normalize(v_normal), u_sunDirection), 0.0);
#ifdef DEMO_SHADOWS
    lambert *= cloudsShadow(v_world);
#endif
    vec3 c = v_color * (u_sunColor * lambert + 0.35 * u_skyColor);
#ifdef DEMO_HAZE
    c = mix(u_hazeColor, c, exp(-cloudsHazeDepth(u_hazeDensity, u_hazeInvScaleHeight, v_eyeZ, v_world.z, v_distance)));
#endif
    gl_FragColor = vec4(c, 1.0);
}
