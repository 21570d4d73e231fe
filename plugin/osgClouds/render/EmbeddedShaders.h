/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The shaders embedded at build time: the table cmake/EmbedShaders.cmake generates (private to
// the library; <osgClouds/Shaders> is the public side).
#ifndef OSGCLOUDS_EMBEDDEDSHADERS_H
#define OSGCLOUDS_EMBEDDEDSHADERS_H 1

#include <cstddef>

namespace osgClouds
{
namespace detail
{

/** One file of shaders/: its own text and its flattened text, each as raw-string chunks that
 *  concatenate to the text (a single literal could exceed a compiler's limit). */
struct EmbeddedShader
{
    const char* name;
    const char* const* raw;
    std::size_t rawChunks;
    const char* const* flat;
    std::size_t flatChunks;
};

/** Sorted by name. */
extern const EmbeddedShader kEmbeddedShaders[];
extern const std::size_t kEmbeddedShaderCount;

} // namespace detail
} // namespace osgClouds

#endif
