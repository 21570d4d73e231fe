#version 120
// osgclouds, the demo: the terrain's fragment shader.
// Lambert under the sun (times the clouds' shadow when DEMO_SHADOWS), the sky's light, and
// distance haze (Koschmieder: 2 % contrast at the visibility) when DEMO_HAZE.

#pragma import_defines(DEMO_SHADOWS, DEMO_HAZE)
varying vec3 v_world;
varying vec3 v_normal;
varying vec3 v_color;
varying float v_distance;
uniform vec3 u_sunDirection;
uniform vec3 u_sunColor;
uniform vec3 u_skyColor;
uniform vec3 u_hazeColor;
uniform float u_hazeDensity;
float cloudsShadow(vec3 worldPos);
void main()
{
    float lambert = max(dot(normalize(v_normal), u_sunDirection), 0.0);
#ifdef DEMO_SHADOWS
    lambert *= cloudsShadow(v_world);
#endif
    vec3 c = v_color * (u_sunColor * lambert + 0.35 * u_skyColor);
#ifdef DEMO_HAZE
    c = mix(u_hazeColor, c, exp(-u_hazeDensity * v_distance));
#endif
    gl_FragColor = vec4(c, 1.0);
}
