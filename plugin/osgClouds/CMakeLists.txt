# The osgClouds library.

# The public headers include the shared optics source from <osgClouds/shaders/...>; the file in
# shaders/ stays the one copy, mirrored into the build tree's include directory.
set(OSGCLOUDS_GENERATED_INCLUDE "${PROJECT_BINARY_DIR}/include")
set(OSGCLOUDS_SHARED_GLSL clouds_optics.glsl)
foreach(glsl IN LISTS OSGCLOUDS_SHARED_GLSL)
    configure_file("${PROJECT_SOURCE_DIR}/shaders/${glsl}"
        "${OSGCLOUDS_GENERATED_INCLUDE}/osgClouds/shaders/${glsl}" COPYONLY)
endforeach()
configure_file("${PROJECT_SOURCE_DIR}/include/osgClouds/Version.in"
    "${OSGCLOUDS_GENERATED_INCLUDE}/osgClouds/Version" @ONLY)

# Private code every in-tree library compiles in (hidden in each): the worker pool, the cell walk
# and the error messages' number formatter (common/).
add_library(osgclouds_common OBJECT common/WorkerPool.cpp)
set_target_properties(osgclouds_common PROPERTIES POSITION_INDEPENDENT_CODE ON
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(osgclouds_common PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(osgclouds_common PRIVATE Threads::Threads osgclouds_warnings)

# The node kit, by area: the medium (volume/), its optics (optics/), the light (lighting/), the GL
# view pass (render/) and the scene-graph node with its serializers (node/).
add_library(osgClouds SHARED
    node/Version.cpp
    optics/Optics.cpp
    volume/CloudVolume.cpp
    volume/CoarsenVolume.cpp
    volume/ProceduralCumulus.cpp
    volume/CloudDetail.cpp
    volume/GridSampling.cpp
    volume/CloudVolumeSequence.cpp
    lighting/LightInputs.cpp
    lighting/LightModel.cpp
    lighting/ScatteredLight.cpp
    lighting/LightingEngine.cpp
    lighting/CloudShadows.cpp
    lighting/SolarPosition.cpp
    render/RenderSettings.cpp
    render/Shaders.cpp
    render/CloudTechnique.cpp
    render/CloudTechniqueLight.cpp
    node/CloudNode.cpp
    node/CloudEffects.cpp
    node/Serializers.cpp
    node/PluginPath.cpp
    $<TARGET_OBJECTS:osgclouds_common>
)
add_library(osgClouds::osgClouds ALIAS osgClouds)

# Every file of shaders/ embedded as a raw string (flattened), regenerated when a shader changes;
# <osgClouds/Shaders> serves them, overridable from OSG_FILE_PATH.
include("${PROJECT_SOURCE_DIR}/cmake/EmbedShaders.cmake")
osgclouds_embed_shaders(osgClouds "${PROJECT_SOURCE_DIR}/shaders" "${CMAKE_CURRENT_BINARY_DIR}/EmbeddedShaders.cpp")
# Private headers are named by area from this directory ("render/EmbeddedShaders.h", which the
# generated file includes too).
target_include_directories(osgClouds PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
# The plugin's directory seen from the library's (PluginPath.cpp).
osgclouds_install_path(OSGCLOUDS_PLUGIN_DIR_FROM_LIB "${CMAKE_INSTALL_LIBDIR}" "${OSGCLOUDS_PLUGIN_DIR}")
target_compile_definitions(osgClouds PRIVATE OSGCLOUDS_LIBRARY
    OSGCLOUDS_PLUGIN_DIR_FROM_LIB="${OSGCLOUDS_PLUGIN_DIR_FROM_LIB}")
target_include_directories(osgClouds PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${OSGCLOUDS_GENERATED_INCLUDE}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(osgClouds
    PUBLIC osgClouds::OpenSceneGraph glm::glm Threads::Threads
    PRIVATE $<BUILD_INTERFACE:osgclouds_warnings>)
# The library finds the plugin installed beside it (PluginPath.cpp) by OSGCLOUDS_PLUGIN_DIR_FROM_LIB,
# and osgDB loads it by name for a scene file's osgClouds classes.
osgclouds_shared_library(osgClouds RPATH "")
install(DIRECTORY "${PROJECT_SOURCE_DIR}/include/osgClouds" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
    PATTERN "*.in" EXCLUDE)
install(DIRECTORY "${OSGCLOUDS_GENERATED_INCLUDE}/osgClouds" DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY "${PROJECT_SOURCE_DIR}/shaders/" DESTINATION ${OSGCLOUDS_SHADER_DIR})

add_subdirectory(reference)
