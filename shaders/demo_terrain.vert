#version 120
// osgclouds, the demo: the terrain's vertex shader (DemoScene::buildTerrain).
varying vec3 v_world;
varying vec3 v_normal;
varying vec3 v_color;
varying float v_distance;
void main()
{
    v_world = gl_Vertex.xyz;
    v_normal = gl_Normal;
    v_color = gl_Color.rgb;
    v_distance = length((gl_ModelViewMatrix * gl_Vertex).xyz);
    gl_Position = gl_ModelViewProjectionMatrix * gl_Vertex;
}
