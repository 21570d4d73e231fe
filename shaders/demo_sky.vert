#version 120
// osgclouds, the demo: the sky's vertex shader (DemoScene::buildSky).
// The sky behind everything: a horizon-to-zenith gradient lit by the sky colour, a
// Henyey-Greenstein aureole (g = 0.76) and the sun's disc (0.27 degrees), a darker ground below
// the horizon. Drawn as one clip-space quad at the far plane; the ray is rebuilt from the inverse
// view-projection.

uniform mat4 u_invViewProj;
uniform vec3 u_eye;
varying vec3 v_dir;
void main()
{
    vec4 far = u_invViewProj * vec4(gl_Vertex.xy, 1.0, 1.0);
    v_dir = far.xyz / far.w - u_eye;
    // Just inside the far plane: exactly at it, rounding may clip the quad away.
    gl_Position = vec4(gl_Vertex.xy, 0.999999, 1.0);
}
