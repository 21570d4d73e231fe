#version 120
// osgclouds, the demo: the sky's fragment shader.
#pragma import_defines(DEMO_HAZE)
varying vec3 v_dir;
uniform vec3 u_sunDirection;
uniform vec3 u_sunColor;
uniform vec3 u_skyColor;
uniform vec3 u_hazeColor;
void main()
{
    vec3 d = normalize(v_dir);
    float h = max(d.z, 0.0);
    vec3 c = u_skyColor * mix(vec3(0.95, 0.95, 0.95), vec3(0.32, 0.52, 1.0), pow(h, 0.45));
    float mu = dot(d, u_sunDirection);
    float g = 0.76;
    float hg = (1.0 - g * g) / pow(1.0 + g * g - 2.0 * g * mu, 1.5);
    c += u_sunColor * 0.02 * hg;
    if (mu > 0.99998889)
        c += u_sunColor * 20.0;
    if (d.z < 0.0)
        c = mix(c, u_skyColor * vec3(0.25, 0.24, 0.22), smoothstep(0.0, 0.05, -d.z));
#ifdef DEMO_HAZE
    c = mix(c, u_hazeColor, 0.5 * (1.0 - smoothstep(0.0, 0.15, abs(d.z))));
#endif
    gl_FragColor = vec4(c, 1.0);
}
