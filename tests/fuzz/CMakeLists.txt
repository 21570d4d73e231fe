# Fuzz targets of the readers and of every option and command-line parser.
#   -DOSGCLOUDS_FUZZ=ON with clang: libFuzzer executables (scripts/run-fuzz runs each for a set time).
#   Otherwise: the same targets with a replay driver, run by CTest over the seeds and the inputs
#   kept in regressions/<target>/ (every finding is kept there).
add_library(osgclouds_fuzz_support STATIC FuzzSupport.cpp)
target_link_libraries(osgclouds_fuzz_support PUBLIC osgClouds::osgCloudsReaders PRIVATE osgclouds_warnings)
target_include_directories(osgclouds_fuzz_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

set(OSGCLOUDS_FUZZ_TARGETS "")
function(osgclouds_fuzz_target name)
    add_executable(${name} ${name}.cpp ${ARGN})
    target_link_libraries(${name} PRIVATE osgclouds_fuzz_support osgclouds_warnings)
    if(OSGCLOUDS_FUZZ)
        target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    else()
        target_sources(${name} PRIVATE replay_main.cpp)
    endif()
    set(OSGCLOUDS_FUZZ_TARGETS ${OSGCLOUDS_FUZZ_TARGETS} ${name} PARENT_SCOPE)
endfunction()

osgclouds_fuzz_target(fuzz_wrf)
osgclouds_fuzz_target(fuzz_vdb)
# OpenVDB's parse in this process, as the reader process runs it (and the answer's decoder).
target_link_libraries(fuzz_vdb PRIVATE osgclouds_vdb_grid)
osgclouds_fuzz_target(fuzz_plugin_options ${PROJECT_SOURCE_DIR}/plugin/osgdb_clouds/PluginOptions.cpp)
target_include_directories(fuzz_plugin_options PRIVATE ${PROJECT_SOURCE_DIR}/plugin/osgdb_clouds)
osgclouds_fuzz_target(fuzz_bench_args ${PROJECT_SOURCE_DIR}/demo/bench/BenchCommon.cpp
                      ${PROJECT_SOURCE_DIR}/demo/bench/PhaseSpec.cpp)
target_include_directories(fuzz_bench_args PRIVATE ${PROJECT_SOURCE_DIR}/demo/bench)
target_link_libraries(fuzz_bench_args PRIVATE osgclouds_cli)
if(TARGET osgclouds_demo_scene)
    osgclouds_fuzz_target(fuzz_demo_args)
    target_link_libraries(fuzz_demo_args PRIVATE osgclouds_demo_scene)
endif()

# The seed writer (netCDF and OpenVDB directly: a cropped real WRF file and a small VDB ball).
add_executable(fuzz_seeds fuzz_seeds.cpp)
if(OSGCLOUDS_SANITIZE MATCHES "undefined")
    set_source_files_properties(fuzz_seeds.cpp PROPERTIES COMPILE_OPTIONS "-fsanitize-recover=alignment,vptr")
endif()
target_include_directories(fuzz_seeds PRIVATE ${OSGCLOUDS_OPENVDB_INCLUDE_DIR} ${OSGCLOUDS_NETCDF_INCLUDE_DIR})
target_link_libraries(fuzz_seeds PRIVATE ${OSGCLOUDS_OPENVDB_LIBRARY} ${OSGCLOUDS_TBB_LIBRARY}
    ${OSGCLOUDS_IMATH_LIBRARY} ${OSGCLOUDS_NETCDF_LIBRARY} osgclouds_warnings)

if(NOT OSGCLOUDS_FUZZ AND OSGCLOUDS_BUILD_TESTS)
    set(seeds ${CMAKE_CURRENT_BINARY_DIR}/seeds)
    add_test(NAME Fuzz.WriteSeeds COMMAND fuzz_seeds ${seeds} ${PROJECT_SOURCE_DIR}/tests/data/wrfout_salem_d01_cropped.nc
        ${PROJECT_SOURCE_DIR}/tests/data/wdas_cloud_sixteenth.vdb)
    set_tests_properties(Fuzz.WriteSeeds PROPERTIES FIXTURES_SETUP osgclouds_fuzz_seeds)
    foreach(target ${OSGCLOUDS_FUZZ_TARGETS})
        set(inputs ${seeds}/${target} ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
        if(target STREQUAL "fuzz_wrf")
            list(APPEND inputs ${PROJECT_SOURCE_DIR}/tests/data/wrfout_salem_d01_cropped.nc)
        elseif(target STREQUAL "fuzz_vdb")
            list(APPEND inputs ${PROJECT_SOURCE_DIR}/tests/data/wdas_cloud_sixteenth.vdb)
        endif()
        add_test(NAME Fuzz.${target}.SeedsAndRegressions COMMAND ${target} ${inputs})
        set_tests_properties(Fuzz.${target}.SeedsAndRegressions PROPERTIES FIXTURES_REQUIRED osgclouds_fuzz_seeds
            PASS_REGULAR_EXPRESSION "replayed [1-9][0-9]* inputs" ENVIRONMENT "TMPDIR=${CMAKE_CURRENT_BINARY_DIR}")
    endforeach()
endif()
