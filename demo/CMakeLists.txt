# Headless OSMesa rendering (osgclouds_headless) for the render tests, the bench and the demo.
add_subdirectory(headless)

# The command line of the bench and the demo (demo/common/): flags, values, JSON output.
add_library(osgclouds_cli STATIC common/CommandLine.cpp)
target_include_directories(osgclouds_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(osgclouds_cli PUBLIC osgClouds::OpenSceneGraph PRIVATE osgclouds_warnings)

# The bench (reproduces the paper's figures, measures accuracy against time).
find_package(benchmark REQUIRED)

add_executable(osgclouds_bench
    bench/main.cpp
    bench/BenchCommon.cpp
    bench/PhaseSpec.cpp
    bench/SamplingCommand.cpp
    bench/PhaseCommand.cpp
    bench/AccuracyCommand.cpp
    bench/SlabCommand.cpp
    bench/PhysicsScene.cpp
    bench/PhysicsCommand.cpp
    bench/InfoCommand.cpp)
if(TARGET osgclouds_headless)
    # render draws through OSG on OSMesa: the harness and libOSMesa first (the link trap, see
    # headless/CMakeLists.txt), ahead of libosgClouds and the libGL its libosg brings in.
    target_sources(osgclouds_bench PRIVATE bench/RenderCommand.cpp bench/RenderFrames.cpp bench/RenderSunRun.cpp
        bench/RenderDetail.cpp bench/RenderOptions.cpp)
    target_compile_definitions(osgclouds_bench PRIVATE OSGCLOUDS_BENCH_RENDER)
    target_link_libraries(osgclouds_bench PRIVATE osgclouds_headless ${OSGCLOUDS_OSMESA_LIBRARY})
endif()
target_link_libraries(osgclouds_bench PRIVATE osgclouds_cli osgClouds::osgCloudsReaders osgClouds::osgCloudsReference benchmark::benchmark osgclouds_warnings)
install(TARGETS osgclouds_bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The flight-trainer demo: the scene in a static library, a windowed viewer (osgclouds, libGL)
# and a headless runner (osgclouds-headless, OSMesa: the harness first, the link trap). The
# viewer runs the headless one when asked, or when there is no display.
unset(OPENSCENEGRAPH_LIBRARIES)
find_package(OpenSceneGraph 3.6 REQUIRED COMPONENTS osgViewer osgGA osgDB osgUtil osgText)
add_library(osgclouds_demo_scene STATIC osgclouds/DemoScene.cpp osgclouds/DemoOptions.cpp)
target_include_directories(osgclouds_demo_scene PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/osgclouds ${OPENSCENEGRAPH_INCLUDE_DIRS})
target_link_libraries(osgclouds_demo_scene PUBLIC osgclouds_cli osgClouds::osgCloudsReaders ${OPENSCENEGRAPH_LIBRARIES} PRIVATE osgclouds_warnings)
if(TARGET osgclouds_headless)
    add_executable(osgclouds-headless osgclouds/headless_main.cpp)
    target_link_libraries(osgclouds-headless PRIVATE osgclouds_headless ${OSGCLOUDS_OSMESA_LIBRARY}
        osgclouds_demo_scene osgclouds_warnings)
    install(TARGETS osgclouds-headless RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
add_executable(osgclouds osgclouds/viewer_main.cpp)
target_link_libraries(osgclouds PRIVATE osgclouds_demo_scene osgclouds_warnings)
install(TARGETS osgclouds RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
