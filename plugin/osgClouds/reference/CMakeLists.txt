# The CPU references: libosgCloudsReference (<osgClouds/reference/...>): the view pass on the CPU
# that the GLSL ray cast is tested against, the path tracer that judges the light, and the
# numerical tests of the optics. The bench and the tests link it; a host that draws clouds does
# not need it.

add_library(osgCloudsReference SHARED
    ReferenceRenderer.cpp
    PathTracer.cpp
    Numerics.cpp
    $<TARGET_OBJECTS:osgclouds_common>
)
add_library(osgClouds::osgCloudsReference ALIAS osgCloudsReference)
target_compile_definitions(osgCloudsReference PRIVATE OSGCLOUDS_REFERENCE_LIBRARY)
# The private headers are named by area from the node kit's directory ("common/WorkerPool.h").
target_include_directories(osgCloudsReference PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/..")
target_link_libraries(osgCloudsReference
    PUBLIC osgClouds::osgClouds
    PRIVATE $<BUILD_INTERFACE:osgclouds_warnings>)
osgclouds_shared_library(osgCloudsReference RPATH "$ORIGIN")

