#version 330 compatibility
// Edge cases of the shader flattener (cmake/EmbedShaders.cmake and plugin/osgClouds/render/Shaders.cpp);
// test_shaders holds the build-time and the run-time result of this directory to each other.
  #  pragma   include	fixture_nested.glsl 	
#pragma include fixture_leaf.glsl
#pragma include fixture_main.frag
#pragma include fixture_empty.glsl
// #pragma include fixture_leaf.glsl
#pragma include
#pragma includes fixture_leaf.glsl
#pragma include fixture_leaf.glsl trailing
float a[2]; vec2 b = vec2(1.0, 2.0); // ; [ ] ${NOT_A_CMAKE_VARIABLE} @ONLY@ \ "quoted"
#define LONG_MACRO(x) \
    (x)
// The raw-string delimiters the generator tries first: )osgc" and )osgc1"

void main() {}
