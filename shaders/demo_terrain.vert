#version 330 compatibility
// osgclouds, the demo: the terrain's vertex shader (DemoScene::buildTerrain). The terrain is in
// world coordinates under the view alone, so the model-view's inverse holds the eye.
out vec3 v_world;
out vec3 v_normal;
out vec3 v_color;
out float v_distance;
out float v_eyeZ;
void main()
{
    v_world = gl_Vertex.xyz;
    v_normal = gl_Normal;
    v_color = gl_Color.rgb;
    v_distance = length((gl_ModelViewMatrix * gl_Vertex).xyz);
    v_eyeZ = (gl_ModelViewMatrixInverse * vec4(0.0, 0.0, 0.0, 1.0)).z;
    gl_Position = gl_ModelViewProjectionMatrix * gl_Vertex;
}
