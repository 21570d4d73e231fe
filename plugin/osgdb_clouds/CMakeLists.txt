# osgdb_clouds: the osgDB plugin (the .clouds pseudo-loader).
add_library(osgdb_clouds MODULE ReaderWriterClouds.cpp PluginOptions.cpp)
target_link_libraries(osgdb_clouds PRIVATE osgClouds::osgCloudsReaders osgclouds_warnings)
# OSG looks for plugins as osgPlugins-<version>/osgdb_<ext>.so on its library path; the build
# tree mirrors the installed layout so tests can point OSG_LIBRARY_PATH at build/lib.
osgclouds_install_rpath(plugin_rpath "${OSGCLOUDS_PLUGIN_DIR}")
set_target_properties(osgdb_clouds PROPERTIES
    PREFIX ""
    INSTALL_RPATH "${plugin_rpath}"
    LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/lib/osgPlugins-${OPENSCENEGRAPH_VERSION}")
install(TARGETS osgdb_clouds LIBRARY DESTINATION ${OSGCLOUDS_PLUGIN_DIR})
