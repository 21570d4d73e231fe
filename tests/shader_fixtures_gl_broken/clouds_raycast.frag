#version 330 compatibility
// A deliberately broken override of the view pass (CloudNode.ABrokenShader... test): it does not
// compile, so the node must log the compiler's output, switch the clouds off and leave the rest
// of the scene rendering.
layout(location = 0) out vec4 clouds_FragColor;
void main()
{
    clouds_FragColor = vec4(this_is_not_declared, 1.0);
}
