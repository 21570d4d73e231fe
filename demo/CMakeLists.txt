# Headless OSMesa rendering (osgclouds_headless) for the render tests, the bench and the demo.
add_subdirectory(headless)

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
    target_sources(osgclouds_bench PRIVATE bench/RenderCommand.cpp)
    target_compile_definitions(osgclouds_bench PRIVATE OSGCLOUDS_BENCH_RENDER)
    target_link_libraries(osgclouds_bench PRIVATE osgclouds_headless ${OSGCLOUDS_OSMESA_LIBRARY})
endif()
target_link_libraries(osgclouds_bench PRIVATE osgClouds::osgClouds benchmark::benchmark osgclouds_warnings)
install(TARGETS osgclouds_bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
