// osgClouds: the clouds' transmittance toward the sun at a world position (1 without clouds).
uniform sampler2D u_cloudsShadowMap;
uniform vec4 u_cloudsShadowArea; // origin.xy, 1 / size.xy of the table
uniform vec4 u_cloudsShadowSun;  // s.x / s.z, s.y / s.z, base plane z, on
float cloudsShadow(vec3 worldPos)
{
    if (u_cloudsShadowSun.w < 0.5)
        return 1.0;
    vec2 u = worldPos.xy + (u_cloudsShadowSun.z - worldPos.z) * u_cloudsShadowSun.xy;
    vec2 st = (u - u_cloudsShadowArea.xy) * u_cloudsShadowArea.zw;
    if (st.x < 0.0 || st.y < 0.0 || st.x > 1.0 || st.y > 1.0)
        return 1.0;
    return texture2D(u_cloudsShadowMap, st).r;
}
