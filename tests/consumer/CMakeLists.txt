# A user's project: finds an installed osgClouds with find_package and uses library and plugin,
# then renders the plugin's node headless (OSMesa) as a host would draw it.
cmake_minimum_required(VERSION 3.20)
project(osgclouds_consumer LANGUAGES CXX)
find_package(osgClouds 0.1 REQUIRED)
# The host's own viewer; headless here, in an OSMesa context.
find_package(OpenSceneGraph 3.6 REQUIRED COMPONENTS osgViewer)
find_library(CONSUMER_OSMESA_LIBRARY NAMES OSMesa REQUIRED)
find_path(CONSUMER_OSMESA_INCLUDE_DIR GL/osmesa.h REQUIRED)
add_executable(consumer main.cpp)
# libOSMesa first, so that its gl* symbols are the ones OSG finds (the link trap).
target_link_libraries(consumer PRIVATE ${CONSUMER_OSMESA_LIBRARY} osgClouds::osgClouds ${OPENSCENEGRAPH_LIBRARIES})
target_include_directories(consumer PRIVATE ${CONSUMER_OSMESA_INCLUDE_DIR} ${OPENSCENEGRAPH_INCLUDE_DIRS})
target_compile_features(consumer PRIVATE cxx_std_17)
target_compile_definitions(consumer PRIVATE
    CONSUMER_PLUGIN_DIR="${osgClouds_PLUGIN_DIR}"
    CONSUMER_SHADER_DIR="${osgClouds_SHADER_DIR}")
