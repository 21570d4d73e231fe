# Unit, property and hard-case tests (GoogleTest, registered with CTest).
find_package(GTest REQUIRED)
include(GoogleTest)

# The real input files the tests read, kept in the repository with their provenance and licences
# (tests/data/README.md): a clone at any path passes its tests with nothing beside it.
set(OSGCLOUDS_TEST_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")

# osgclouds_add_test(<name> <sources>...): one GoogleTest executable; each TEST is its own CTest case.
function(osgclouds_add_test name)
    # LOCK <resource>: every test of the executable holds it (a file it shares with another test).
    cmake_parse_arguments(T "" "LOCK" "" ${ARGN})
    add_executable(${name} ${T_UNPARSED_ARGUMENTS})
    target_link_libraries(${name} PRIVATE osgClouds::osgCloudsReaders osgClouds::osgCloudsReference GTest::gtest GTest::gtest_main osgclouds_warnings)
    # The tests' own headers (support/, SlabIntegralEquation.h) from any test source or header.
    target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(${name} PRIVATE
        OSGCLOUDS_TEST_DATA_DIR="${OSGCLOUDS_TEST_DATA_DIR}"
        OSGCLOUDS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    if(T_LOCK)
        gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES RESOURCE_LOCK ${T_LOCK})
    else()
        gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
    endif()
endfunction()

# A host's cost of the node kit's main header: at most 900 lines of project headers, no <thread>.
add_test(NAME Headers.CloudNodeAloneIsSmall COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER}
    "-DINCLUDES=${PROJECT_SOURCE_DIR}/include;${PROJECT_BINARY_DIR}/include" -DMAX_LINES=900
    -DWORK=${CMAKE_CURRENT_BINARY_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/header_budget.cmake)

osgclouds_add_test(test_optics test_optics.cpp)
osgclouds_add_test(test_optics_hardcases test_optics_hardcases.cpp)
osgclouds_add_test(test_cloudvolume test_cloudvolume.cpp test_cloudvolume_repair.cpp)
osgclouds_add_test(test_procedural test_procedural.cpp)
osgclouds_add_test(test_detail test_detail.cpp)
osgclouds_add_test(test_pathtracer test_pathtracer.cpp test_pathtracer_trilinear.cpp)

# The GLSL copy of the optics, compiled and run by Mesa in an OSMesa context. Links libOSMesa and
# neither libGL nor OSG (shared/docs/DESIGN.md, the link trap); uses the headers only.
find_library(OSGCLOUDS_OSMESA_LIBRARY NAMES OSMesa)
find_path(OSGCLOUDS_OSMESA_INCLUDE_DIR GL/osmesa.h)
if(OSGCLOUDS_OSMESA_LIBRARY AND OSGCLOUDS_OSMESA_INCLUDE_DIR)
    add_executable(test_glsl_optics test_glsl_optics.cpp)
    target_include_directories(test_glsl_optics PRIVATE
        $<TARGET_PROPERTY:osgClouds,INTERFACE_INCLUDE_DIRECTORIES> ${OSGCLOUDS_OSMESA_INCLUDE_DIR})
    target_link_libraries(test_glsl_optics PRIVATE ${OSGCLOUDS_OSMESA_LIBRARY} glm::glm GTest::gtest GTest::gtest_main
        osgclouds_warnings)
    target_compile_definitions(test_glsl_optics PRIVATE OSGCLOUDS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(test_glsl_optics DISCOVERY_TIMEOUT 60)

    # The GLSL view pass against the CPU one (ReferenceRenderer), by Mesa in an OSMesa context. It
    # needs the library, which links libosg and so libGL: libOSMesa comes first in the link line,
    # so that it is the executable's first NEEDED entry and every gl* symbol binds to it.
    add_executable(test_glsl_raycast test_glsl_raycast.cpp)
    target_include_directories(test_glsl_raycast PRIVATE ${OSGCLOUDS_OSMESA_INCLUDE_DIR})
    target_link_libraries(test_glsl_raycast PRIVATE ${OSGCLOUDS_OSMESA_LIBRARY} osgClouds::osgCloudsReference GTest::gtest
        GTest::gtest_main osgclouds_warnings)
    gtest_discover_tests(test_glsl_raycast DISCOVERY_TIMEOUT 60)
else()
    message(SEND_ERROR "OSMesa not found (Debian: libosmesa6-dev): the GLSL optics test cannot be built")
endif()

# cmake --install, then find_package(osgClouds) from a separate user project that loads
# procedural.clouds and draws it headless (lit as the default preset), and the installed bench,
# demo and plugin (through osgconv) run with no LD_LIBRARY_PATH.
find_program(OSGCLOUDS_OSGCONV osgconv)
add_test(NAME InstallAndFindPackage
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
            -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer "-DSANITIZE=${OSGCLOUDS_SANITIZE}"
            "-DOSGCONV=${OSGCLOUDS_OSGCONV}" "-DPRELOAD=${OSGCLOUDS_SANITIZER_RUNTIME}"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
set_tests_properties(InstallAndFindPackage PROPERTIES TIMEOUT 600 RESOURCE_LOCK osgclouds_demo
    PASS_REGULAR_EXPRESSION "consumer ok: 192 cells.*consumer lit ok.*installed kit ok")

# The osgDB plugin from the build tree.
osgclouds_add_test(test_plugin test_plugin.cpp)
target_link_libraries(test_plugin PRIVATE ${OPENSCENEGRAPH_LIBRARIES})
target_compile_definitions(test_plugin PRIVATE OSGCLOUDS_PLUGIN_PARENT_DIR="${PROJECT_BINARY_DIR}/lib")
add_dependencies(test_plugin osgdb_clouds osgclouds_vdb_reader)
target_compile_definitions(test_plugin PRIVATE OSGCLOUDS_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")

# The bench's command line: results of the documented commands, and clear errors for bad ones.
function(osgclouds_bench_test name rc)
    cmake_parse_arguments(B "" "ERR;JSON;OUT;REJECT_OUT" "ARGS" ${ARGN})
    string(REPLACE ";" "|" args "${B_ARGS}")
    add_test(NAME Bench.${name} COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:osgclouds_bench> "-DARGS=${args}"
        -DEXPECT_RC=${rc} "-DEXPECT_ERR=${B_ERR}" "-DJSON_CHECKS=${B_JSON}" "-DEXPECT_OUT=${B_OUT}"
        "-DREJECT_OUT=${B_REJECT_OUT}" -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_cli.cmake)
endfunction()
if(OSGCLOUDS_BUILD_DEMO)
    # The issue's example: exact eq. 6 shares at k = 0.87 (1 - F(cos 40 deg) = 0.65583609...).
    osgclouds_bench_test(SamplingFigure6Json 0
        ARGS sampling --phase schlick --k 0.87 --samples 100 --bins 0,40,50,100,180 --json
        JSON "bins_deg.0=0|bins_deg.1=40|bins_deg.2=50|bins_deg.3=100|bins_deg.4=180|samples=100|sampler=importance|expected_fraction.0~^0.655836093|expected_fraction.1~^0.1019059|expected_fraction.2~^0.1955946|expected_fraction.3~^0.0466632|note~illustrative|fraction.0~^0")
    osgclouds_bench_test(SamplingGMapsToK 0
        ARGS sampling --phase schlick --g 0.87 --samples 1000 --json
        JSON "k~^0.98632335|g=0.87|expected_fraction.0~^0.95059")
    osgclouds_bench_test(SamplingMixtureHasUnitWeights 0
        ARGS sampling --phase mix --g 0.6 --sampler mixture --samples 5000 --json
        JSON "weight_mean=1|weight_variance=0|sampler=mixture")
    osgclouds_bench_test(SamplingHGUniform 0 ARGS sampling --phase hg --g -0.5 --sampler uniform --samples 20000 --json
        JSON "phase=hg|g=-0.5|sampler_detail=uniform sphere")
    osgclouds_bench_test(SamplingRayleighTable 0 ARGS sampling --phase rayleigh --samples 1000)
    osgclouds_bench_test(RejectsUnknownPhase 2 ARGS sampling --phase mie ERR "unknown --phase 'mie'")
    osgclouds_bench_test(RejectsKOutsideRange 2 ARGS sampling --k 1.5 ERR "--k = 1.5 is outside \\[-1, 1\\]")
    osgclouds_bench_test(RejectsKBelowRange 2 ARGS sampling --k -1.01 ERR "--k = -1.01 is outside")
    osgclouds_bench_test(RejectsNaNK 2 ARGS sampling --k nan ERR "--k: 'nan' is not a finite number")
    osgclouds_bench_test(RejectsNegativeSamples 2 ARGS sampling --samples -5 ERR "--samples: -5 is outside")
    osgclouds_bench_test(RejectsZeroSamples 2 ARGS sampling --samples 0 ERR "--samples: 0 is outside")
    osgclouds_bench_test(RejectsBinsOutOfOrder 2 ARGS sampling --bins 0,50,40,180 ERR "edges must increase strictly")
    osgclouds_bench_test(RejectsBinsOutsideRange 2 ARGS sampling --bins 0,90,200 ERR "edge 200 is outside")
    osgclouds_bench_test(RejectsSingleBinEdge 2 ARGS sampling --bins 40 ERR "at least two edges")
    osgclouds_bench_test(RejectsGarbageBins 2 ARGS sampling --bins 0,x,180 ERR "'x' is not a finite number")
    osgclouds_bench_test(RejectsUnknownSampler 2 ARGS sampling --sampler best ERR "unknown --sampler 'best'")
    osgclouds_bench_test(RejectsMissingValue 2 ARGS sampling --samples ERR "--samples needs a value")
    osgclouds_bench_test(RejectsKWithG 2 ARGS sampling --k 0.5 --g 0.5 ERR "not both")
    osgclouds_bench_test(RejectsUnknownOption 2 ARGS sampling --colour red ERR "unknown argument '--colour'")
    osgclouds_bench_test(RejectsUnknownCommand 2 ARGS render-everything ERR "unknown subcommand")
    osgclouds_bench_test(RejectsNegativeBeta 2 ARGS sampling --phase mix --beta-rayleigh -1 ERR ">= 0")
    osgclouds_bench_test(RejectsBadMinTime 2 ARGS phase --min-time 0 ERR "--min-time")
    osgclouds_bench_test(InfoWrfJson 0 ARGS info ${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc --time 0 --json
        JSON "source=wrf|nx=10|ny=8|time_steps=4|time=2005-09-21_00:00:00|variables_missing=|variables_used~QCLOUD,QICE,QSNOW,QRAIN,QGRAUP|cloudy_columns~^[1-9]|column_optical_depth.1~^[0-9]|geo_projection=Lambert conformal|geo_map_proj=1|geo_true_latitudes.0=30|geo_map_factor_range.0>0.999|geo_map_factor_range.1<1.001")
    osgclouds_bench_test(InfoProcedural 0 ARGS info procedural.clouds --json JSON "source=plugin|nx=400|nz=50")
    # The plugin is found where the build puts it (an installed one is found next to libosg).
    set_tests_properties(Bench.InfoProcedural PROPERTIES ENVIRONMENT "OSG_LIBRARY_PATH=${PROJECT_BINARY_DIR}/lib")
    osgclouds_bench_test(InfoRejectsNotWrf 1 ARGS info ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt.nc ERR "cannot open as netCDF")
    # A fractional time interpolates, as the plugin's time= does.
    osgclouds_bench_test(InfoWrfFractionalTime 0 ARGS info ${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc --time 1.5 --json
        JSON "time_step=1.5|time_steps=4|nx=10")
    osgclouds_bench_test(InfoRejectsLateTime 1 ARGS info ${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc --time 9 ERR "time step 9")
    # An unwritable --plot is named before the work, not blamed on gnuplot.
    osgclouds_bench_test(SamplingPlotNotWritable 1 ARGS sampling --samples 10 --plot ${CMAKE_CURRENT_BINARY_DIR}/no_such_dir/fig6.png
        ERR "--plot: '[^']*no_such_dir/fig6[.]png' is not writable")
    osgclouds_bench_test(AccuracyPlotNotWritable 1 ARGS accuracy --quiet --plot ${CMAKE_CURRENT_BINARY_DIR}/no_such_dir/accuracy.png
        ERR "--plot: '[^']*no_such_dir/accuracy[.]png' is not writable")
    if(TARGET osgclouds_headless)
        # render on a small field and a small frame: the JSON's shape, every mode drawn, the
        # sun run caught up, no GL error (the figures themselves come from the full run).
        osgclouds_bench_test(RenderSmallJson 0
            ARGS render --size 64x48 --frames 2 --warmup 1 --nx 40 --ny 40 --nz 10 --sun-changes 5 --pt-paths 8
                 --pt-size 16x10 --quiet --json
            JSON "modes.0.mode=naive|modes.1.mode=default|modes.2.mode=octaves|modes.3.mode=rtrc|modes.4.mode=cvvr|modes.5.mode=paper|modes.0.samples_per_pixel=128|modes.5.finite~ON|modes.5.pt_image_error~^[0-9]|paper_table1.2.fps~^25.8|default_over_octaves_frame_ms~^[0-9]|default_over_octaves_relight_ms~^[0-9]|gl_errors=0|sun_changes.caught_up~ON|sun_changes.changes=5|sun_changes.flicker.complete~ON|sun_changes.flicker.frame_to_frame_rms_max~^[0-9]|sun_changes.flicker.reseed_rms~^[0-9]")
        # A real file: the WRF sample drawn in the default mode, written as PNG.
        # Sub-grid detail: the columns keep their optical depth, the edge view is found and its
        # high-frequency share is measured, every mode has the detail.
        osgclouds_bench_test(RenderDetailFigures 0
            ARGS render --size 96x72 --frames 1 --warmup 0 --nx 60 --ny 60 --nz 12 --modes default,paper
                 --sun-changes 0 --pt-paths 0 --detail on --detail-scale 4000 --quiet --json
            JSON "detail=ON|detail_strength=1|column_tau_change<0.05|column_tau_change>0|edge_view.distance_to_edge_m=2000|modes.0.high_frequency_share>0|modes.1.high_frequency_share>0|gl_errors=0")
        osgclouds_bench_test(RenderRejectsABadDetail 2 ARGS render --detail maybe ERR "--detail: 'maybe' is neither on nor off")
        osgclouds_bench_test(RenderWrfVolume 0
            ARGS render --volume ${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc --size 160x120
                 --modes default --frames 1 --warmup 0 --sun-changes 0 --pt-paths 0 --quiet --json
                 --out ${CMAKE_CURRENT_BINARY_DIR}/render_wrf
            JSON "modes.0.mode=default|modes.0.finite~ON|modes.0.coverage~^0[.][0-9]*[1-9]|modes.0.png~render_default.png|gl_errors=0")
        osgclouds_bench_test(RenderVdbVolume 0
            ARGS render --volume ${OSGCLOUDS_TEST_DATA_DIR}/wdas_cloud_sixteenth.vdb --size 160x120
                 --modes default --frames 1 --warmup 0 --sun-changes 0 --pt-paths 0 --quiet --json
                 --out ${CMAKE_CURRENT_BINARY_DIR}/render_vdb
            JSON "modes.0.mode=default|modes.0.finite~ON|modes.0.coverage~^0[.][0-9]*[1-9]|modes.0.png~render_default.png|gl_errors=0")
        # A file framed on its clouds (the WRF deck fills 79 % of the frame, the old view 9 %;
        # Disney's cloud 40 %, the old 25 %), its own grid in the JSON and the table's header,
        # no NaN anywhere (pt err is '-' or null where it is not computed).
        set(no_nan "(^|[^A-Za-z_])-?([nN][aA][nN]|[iI][nN][fF])([^A-Za-z_]|$)")
        osgclouds_bench_test(RenderWrfVolumeFramed 0
            ARGS render --volume ${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc --size 160x120
                 --modes default --frames 1 --warmup 0 --sun-changes 0 --pt-paths 0 --quiet --json
                 --out ${CMAKE_CURRENT_BINARY_DIR}/render_wrf_framed
            JSON "modes.0.cloud_fraction>0.6|grid.nx=10|grid.ny=8|grid.nz=54|grid.extent_km.0>299.9|grid.extent_km.0<300.1|grid.extent_km.1>239.9|grid.extent_km.1<240.1|view.framed=clouds|view.down_deg~^43[.]0|modes.0.pt_image_error=|gl_errors=0"
            REJECT_OUT "${no_nan}")
        osgclouds_bench_test(RenderWrfVolumeTable 0
            ARGS render --volume ${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc --size 64x48
                 --modes naive,default --frames 1 --warmup 0 --sun-changes 0 --pt-paths 8 --pt-size 16x10 --quiet
            OUT "wrfout_salem_d01_cropped[.]nc: grid 10x8x54, 300 x 240 x 11[.]6 km.*\nnaive .* - .*\ndefault .*[0-9]%.*pt err: each mode"
            REJECT_OUT "${no_nan}")
        osgclouds_bench_test(RenderVdbVolumeFramed 0
            ARGS render --volume ${OSGCLOUDS_TEST_DATA_DIR}/wdas_cloud_sixteenth.vdb --size 160x120
                 --modes default --frames 1 --warmup 0 --sun-changes 0 --pt-paths 0 --quiet --json
                 --out ${CMAKE_CURRENT_BINARY_DIR}/render_vdb_framed
            JSON "modes.0.cloud_fraction>0.33|grid.nx=126|grid.ny=154|grid.nz=86|view.framed=clouds|modes.0.pt_image_error=|gl_errors=0"
            REJECT_OUT "${no_nan}")
        osgclouds_bench_test(RenderVdbVolumeTable 0
            ARGS render --volume ${OSGCLOUDS_TEST_DATA_DIR}/wdas_cloud_sixteenth.vdb --size 64x48
                 --modes default --frames 1 --warmup 0 --sun-changes 0 --pt-paths 0 --quiet
            OUT "wdas_cloud_sixteenth[.]vdb: grid 126x154x86, 4[.]2 x 5[.]13 x 2[.]87 km.*\ndefault .* - "
            REJECT_OUT "${no_nan}")
        # The flat wide deck of the issue: the plugin's 400 km x 400 km x 10 km field as a file
        # (44 % of the frame; the old view, a sliver on the horizon, 6 %).
        osgclouds_bench_test(RenderFlatDeckVolume 0
            ARGS render --volume procedural.clouds --size 160x120 --modes default --frames 1 --warmup 0
                 --sun-changes 0 --pt-paths 0 --quiet --json
            JSON "modes.0.cloud_fraction>0.3|grid.nx=400|grid.nz=50|view.framed=clouds|gl_errors=0"
            REJECT_OUT "${no_nan}")
        set_tests_properties(Bench.RenderFlatDeckVolume PROPERTIES ENVIRONMENT "OSG_LIBRARY_PATH=${PROJECT_BINARY_DIR}/lib")
        osgclouds_bench_test(InfoVdbJson 0
            ARGS info ${OSGCLOUDS_TEST_DATA_DIR}/wdas_cloud_sixteenth.vdb --json
            JSON "source=openvdb|grid=density|active_voxels=415642|nx=126|ny=154|nz=86|max_extinction~^0.05|negative_densities=0")
        osgclouds_bench_test(InfoMissingVdb 1
            ARGS info ${OSGCLOUDS_TEST_DATA_DIR}/missing.vdb ERR "missing.vdb: cannot open")
        # osgconv itself (Debian's openscenegraph package), both formats.
        find_program(OSGCLOUDS_OSGCONV osgconv)
        if(OSGCLOUDS_OSGCONV)
            foreach(format osgt osgb)
                add_test(NAME Osgconv.RoundTripWrf_${format} COMMAND ${CMAKE_COMMAND}
                    -DOSGCONV=${OSGCLOUDS_OSGCONV} -DBENCH=$<TARGET_FILE:osgclouds_bench>
                    -DPLUGIN_DIR=${PROJECT_BINARY_DIR}/lib -DLIB_DIR=$<TARGET_FILE_DIR:osgClouds>
                    -DSOURCE=${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc.clouds
                    -DPLAIN=${OSGCLOUDS_TEST_DATA_DIR}/wrfout_salem_d01_cropped.nc
                    -DOUT=${CMAKE_CURRENT_BINARY_DIR}/osgconv_wrf.${format}
                    "-DPRELOAD=${OSGCLOUDS_SANITIZER_RUNTIME}"
                    -P ${CMAKE_CURRENT_SOURCE_DIR}/osgconv_roundtrip.cmake)
                set_tests_properties(Osgconv.RoundTripWrf_${format} PROPERTIES TIMEOUT 300)
            endforeach()
            # osgconv_expect(<name> <rc|nonzero> <regex> [BUDGET_MB mb] ARGS ...): osgconv must end so.
            function(osgconv_expect name rc expect)
                cmake_parse_arguments(C "" "BUDGET_MB" "ARGS" ${ARGN})
                string(REPLACE ";" "|" args "${C_ARGS}")
                add_test(NAME Osgconv.${name} COMMAND ${CMAKE_COMMAND} -DOSGCONV=${OSGCLOUDS_OSGCONV}
                    "-DARGS=${args}" -DEXPECT_RC=${rc} "-DEXPECT=${expect}" "-DBUDGET_MB=${C_BUDGET_MB}"
                    -DPLUGIN_DIR=${PROJECT_BINARY_DIR}/lib -DLIB_DIR=$<TARGET_FILE_DIR:osgClouds>
                    -DWORK=${CMAKE_CURRENT_BINARY_DIR}/osgconv_${name} "-DPRELOAD=${OSGCLOUDS_SANITIZER_RUNTIME}"
                    -P ${CMAKE_CURRENT_SOURCE_DIR}/osgconv_expect.cmake)
                set_tests_properties(Osgconv.${name} PROPERTIES TIMEOUT 300)
            endfunction()
            # The bare volume: osgconv writes nodes only (it crashed, rc 139): refused with the way out.
            osgconv_expect(VolumeOptionIsRefusedNotACrash nonzero "osgconv cannot write.*convert without it"
                ARGS -O "volume nx=20 ny=20 nz=5" procedural.clouds x.osgt)
            # The procedural field over the memory budget: refused before it allocates (it grew to 4.4 GB).
            osgconv_expect(ProceduralFieldHeldToTheBudget nonzero "4096 x 4096 x 16 cells need 4096 MB, over the memory budget of 500 MB"
                BUDGET_MB 500 ARGS -O "nx=4096 ny=4096 nz=16" procedural.clouds o.osgb)
            # Formats that cannot hold a CloudNode (.osg wrote 0 bytes, .ive a bare Group).
            foreach(format osg ive)
                osgconv_expect(Refuses_${format} 0 "[.]${format} cannot hold a CloudNode"
                    ARGS -O "nx=20 ny=20 nz=5" procedural.clouds x.${format})
            endforeach()
            osgconv_expect(RefusesUnknownOption nonzero "has no option 'foo' [(]its options: nx, ny"
                ARGS -O "nx=20 ny=20 nz=5 foo=bar" procedural.clouds x.osgt)
            # A damaged scene file fails the conversion, with the reason (it wrote Volume { NULL }).
            add_test(NAME Osgconv.DamagedOsgtFails COMMAND ${CMAKE_COMMAND} -DOSGCONV=${OSGCLOUDS_OSGCONV}
                -DPLUGIN_DIR=${PROJECT_BINARY_DIR}/lib -DLIB_DIR=$<TARGET_FILE_DIR:osgClouds>
                -DWORK=${CMAKE_CURRENT_BINARY_DIR}/osgconv_damaged "-DPRELOAD=${OSGCLOUDS_SANITIZER_RUNTIME}"
                -P ${CMAKE_CURRENT_SOURCE_DIR}/osgconv_damaged.cmake)
            set_tests_properties(Osgconv.DamagedOsgtFails PROPERTIES TIMEOUT 300)
        else()
            add_test(NAME Osgconv.RoundTripWrf COMMAND ${CMAKE_COMMAND} -E false)
            message(WARNING "osgconv not found (Debian package openscenegraph): Osgconv.RoundTripWrf fails")
        endif()
        osgclouds_bench_test(RenderRejectsUnknownMode 2 ARGS render --modes fast ERR "unknown mode 'fast'")
        osgclouds_bench_test(RenderRejectsBadSize 2 ARGS render --size 0x10 ERR "--size")
        osgclouds_bench_test(RenderRejectsBadPriority 2 ARGS render --light-priority high ERR "--light-priority")
    endif()
endif()
osgclouds_add_test(test_lighting test_lighting.cpp)
osgclouds_add_test(test_lighting_engine test_lighting_engine.cpp)
# The private thread pool, built from the kit's own objects.
osgclouds_add_test(test_workerpool test_workerpool.cpp $<TARGET_OBJECTS:osgclouds_common>)
target_include_directories(test_workerpool PRIVATE "${PROJECT_SOURCE_DIR}/plugin/osgClouds")
osgclouds_add_test(test_scattered_light test_scattered_light.cpp)
if(OSGCLOUDS_BUILD_DEMO)
    # The path tracer's slab: the documented results (tests/SLAB_REFERENCES.md) and bad arguments.
    osgclouds_bench_test(SlabAlbedoOneConservesEnergy 0
        ARGS slab --albedo 1 --tau 2 --paths 20000 --seed 3 --json
        JSON "R_plus_T=1|published.R_plus_T=1|published.source~albedo 1|paths=20000|albedo=1|tau=2|mu0=1|phase=isotropic|R~^0[.]|T~^0[.]|R_se~^0[.]|T_se~^0[.]|T_direct~^0[.]1|A~.|ms~.|seed=3|max_bounces=-1|cancelled=OFF")
    osgclouds_bench_test(SlabPublishedObliqueIsotropic 0
        ARGS slab --albedo 0.99 --tau 1 --mu0 0.5 --paths 200000 --json
        JSON "published.R~^0[.]48652|published.T~^0[.]49163|published.source~van de Hulst.*vol. 1|R~^0[.]48|T~^0[.]49|published.R_diff_se~^-?[0-2][.]|published.T_diff_se~^-?[0-2][.]")
    osgclouds_bench_test(SlabPublishedHenyeyGreenstein 0
        ARGS slab --albedo 0.9 --tau 2 --phase hg --g 0.75 --paths 200000 --json
        JSON "phase=hg|g=0.75|published.R~^0[.]09739|published.T~^0[.]6609[56]|published.source~Table 35|published.R_diff_se~^-?[0-2][.]|published.T_diff_se~^-?[0-2][.]")
    osgclouds_bench_test(SlabSummary 0 ARGS slab --albedo 0.5 --tau 0.5 --paths 10000 --threads 2 --max-bounces 3)
    osgclouds_bench_test(RejectsSlabAlbedoAboveOne 2 ARGS slab --albedo 1.5 ERR "--albedo = 1.5 is outside \\[0, 1\\]")
    osgclouds_bench_test(RejectsSlabNegativeAlbedo 2 ARGS slab --albedo -0.1 ERR "--albedo = -0.1 is outside \\[0, 1\\]")
    osgclouds_bench_test(RejectsSlabNaNAlbedo 2 ARGS slab --albedo nan ERR "--albedo: 'nan' is not a finite number")
    osgclouds_bench_test(RejectsSlabNegativeTau 2 ARGS slab --tau -1 ERR "--tau = -1 is outside \\[0, 10000\\]")
    osgclouds_bench_test(RejectsSlabZeroPaths 2 ARGS slab --paths 0 ERR "--paths: 0 is outside")
    osgclouds_bench_test(RejectsSlabUnknownPhase 2 ARGS slab --phase mie ERR "unknown --phase 'mie'")
    osgclouds_bench_test(RejectsSlabGOutsideRange 2 ARGS slab --phase hg --g 1.5 ERR "--g = 1.5 is outside \\[-1, 1\\]")
    osgclouds_bench_test(RejectsSlabBadMu0 2 ARGS slab --mu0 0 ERR "--mu0 = 0 is outside \\(0, 1\\]")
    osgclouds_bench_test(RejectsSlabBadMaxBounces 2 ARGS slab --max-bounces -2 ERR "--max-bounces: -2 is outside")
    osgclouds_bench_test(RejectsSlabUnknownOption 2 ARGS slab --colour red ERR "unknown argument '--colour'")
endif()
osgclouds_add_test(test_reference_renderer test_reference_renderer.cpp test_reference_renderer_work.cpp)
osgclouds_add_test(test_cloudeffects test_cloudeffects.cpp)
# The serializers: a CloudNode through .osgt/.osgb, and the WRF sample read as a node through
# the plugin, written and read back (what osgconv storm.nc.clouds storm.osgt does).
osgclouds_add_test(test_serializers test_serializers.cpp)
target_compile_definitions(test_serializers PRIVATE OSGCLOUDS_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}"
    OSGCLOUDS_PLUGIN_PARENT_DIR="${PROJECT_BINARY_DIR}/lib")

# The WRF reader on the sample in tests/data, and on broken files it writes here.
osgclouds_add_test(test_solar test_solar.cpp)
osgclouds_add_test(test_vdb test_vdb.cpp)
target_compile_definitions(test_vdb PRIVATE OSGCLOUDS_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
# The reader process's answer, decoded as readVdb() does (the library keeps it private).
target_link_libraries(test_vdb PRIVATE osgclouds_vdb_grid)
add_dependencies(test_vdb osgclouds_vdb_reader)
# Bench.InfoCountsRepairsOnce has test_wrf write its synthetic file again: they share it.
osgclouds_add_test(test_wrf test_wrf.cpp test_wrf_placement.cpp LOCK synthetic_wrf)
target_include_directories(test_wrf PRIVATE ${OSGCLOUDS_NETCDF_INCLUDE_DIR})
target_link_libraries(test_wrf PRIVATE ${OSGCLOUDS_NETCDF_LIBRARY})
target_compile_definitions(test_wrf PRIVATE OSGCLOUDS_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
if(OSGCLOUDS_BUILD_DEMO)
    add_test(NAME Bench.InfoCountsRepairsOnce COMMAND ${CMAKE_COMMAND} -DTEST_WRF=$<TARGET_FILE:test_wrf>
        -DBENCH=$<TARGET_FILE:osgclouds_bench> -DFILE=${CMAKE_CURRENT_BINARY_DIR}/synthetic_wrf.nc
        -P ${CMAKE_CURRENT_SOURCE_DIR}/info_repairs.cmake)
    set_tests_properties(Bench.InfoCountsRepairsOnce PROPERTIES RESOURCE_LOCK synthetic_wrf)
    # The physics suite (lighting modes against the path tracer, view by view), at tiny settings:
    # every key of two views and two modes there, and a finite number in each figure; then the
    # table and the images; then bad arguments, each named.
    set(num "~^-?[0-9]")
    set(checks "command=physics|width=12|height=8|tracer.medium=trilinear|tracer.paths_per_pixel=4|tracer.seed=3"
        "field.field_seed=2|field.peak_extinction_per_m~^0.05|field.column_optical_depth.median${num}"
        "field.column_optical_depth.max${num}|wall_ms${num}|views.0.view=above|views.1.view=slab"
        "views.0.sun_elevation_deg=60|views.1.sun_elevation_deg=60|views.1.mu0~^0.866"
        "views.1.slab_reflectance${num}|views.1.slab_reflectance_stderr${num}|views.1.slab_flux_reflectance${num}"
        "views.1.slab_flux_reflectance_stderr${num}|views.1.optical_depth.column_median>29.9|views.1.optical_depth.column_median<30.1")
    foreach(v 0 1)
        list(APPEND checks "views.${v}.tracer_noise${num}|views.${v}.cloud_pixels~^[1-9]|views.${v}.sees~."
            "views.${v}.tracer.paths_per_pixel=4|views.${v}.tracer.ms${num}|views.${v}.camera.fovy_deg${num}"
            "views.${v}.single_scatter_control.rmse${num}|views.${v}.single_scatter_control.brightness_ratio${num}"
            "views.${v}.modes.0.mode=default|views.${v}.modes.1.mode=rtrc")
        foreach(d view_median view_p90 view_max column_median column_max)
            list(APPEND checks "views.${v}.optical_depth.${d}${num}")
        endforeach()
        foreach(m 0 1)
            foreach(k rmse rmse_minus_noise brightness_ratio p90_ratio ms relight_ms render_ms)
                list(APPEND checks "views.${v}.modes.${m}.${k}${num}")
            endforeach()
        endforeach()
    endforeach()
    list(APPEND checks "views.1.modes.0.reflectance${num}|views.1.modes.1.reflectance${num}")
    string(REPLACE ";" "|" checks "${checks}")
    osgclouds_bench_test(PhysicsTinyJson 0
        ARGS physics --views above,slab --modes default,rtrc --paths 4 --size 12x8 --supersample 1 --trace-seed 3
             --threads 2 --json
        JSON "${checks}")
    # Every mode's own light model and view pass, the albedo and the sun overridden.
    osgclouds_bench_test(PhysicsOverridesJson 0
        ARGS physics --views side --modes naive,paper,cvvr --paths 2 --size 8x6 --supersample 1 --seed 7
             --albedo 0.9 --peak-extinction 0.03 --sun-elevation 45 --sun-azimuth 90 --no-control --json
        JSON "field.field_seed=7|field.albedo~^0.9|field.peak_extinction_per_m>0.0299|field.peak_extinction_per_m<0.0301|views.0.sun_elevation_deg=45|views.0.sun_azimuth_deg=90|views.0.single_scatter_control=|views.0.modes.0.mode=naive|views.0.modes.2.mode=cvvr|views.0.modes.2.brightness_ratio${num}")
    osgclouds_bench_test(PhysicsTableAndPng 0
        ARGS physics --views nadir,sun,flank --modes paper --paths 2 --size 12x8 --supersample 1 --threads 2
             --out ${CMAKE_CURRENT_BINARY_DIR}/physics_png
        ERR "wrote .*physics_nadir[.]png.*wrote .*physics_sun[.]png.*wrote .*physics_flank[.]png"
        OUT "nadir: .*sun: .*flank: .*largest tracer noise")
    osgclouds_bench_test(RejectsPhysicsSizeWithoutX 2 ARGS physics --size 16 ERR "--size: '16' is not WxH")
    osgclouds_bench_test(RejectsPhysicsZeroWidth 2 ARGS physics --size 0x12 ERR "--size: 0 is outside")
    osgclouds_bench_test(RejectsPhysicsGarbageHeight 2 ARGS physics --size 16xa ERR "--size: 'a' is not an integer")
    osgclouds_bench_test(RejectsPhysicsZeroPaths 2 ARGS physics --paths 0 ERR "--paths: 0 is outside")
    osgclouds_bench_test(RejectsPhysicsNegativeSeed 2 ARGS physics --seed -1 ERR "--seed: -1 is outside")
    osgclouds_bench_test(RejectsPhysicsNegativeTraceSeed 2 ARGS physics --trace-seed -1 ERR "--trace-seed: -1 is outside")
    osgclouds_bench_test(RejectsPhysicsBigSupersample 2 ARGS physics --supersample 9 ERR "--supersample: 9 is outside")
    osgclouds_bench_test(RejectsPhysicsZeroExtinction 2 ARGS physics --peak-extinction 0 ERR "--peak-extinction = 0 is outside")
    osgclouds_bench_test(RejectsPhysicsNaNExtinction 2 ARGS physics --peak-extinction nan ERR "'nan' is not a finite number")
    osgclouds_bench_test(RejectsPhysicsBadAzimuth 2 ARGS physics --camera-azimuth 400 ERR "--camera-azimuth = 400 is outside")
    osgclouds_bench_test(RejectsPhysicsUnknownView 2 ARGS physics --views above,up ERR "--views: unknown view 'up' \\(known: above, nadir, side, below, sun, slab, flank\\)")
    osgclouds_bench_test(RejectsPhysicsRepeatedView 2 ARGS physics --views sun,sun ERR "--views: 'sun' given twice")
    osgclouds_bench_test(RejectsPhysicsUnknownMode 2 ARGS physics --modes default,fancy ERR "--modes: unknown mode 'fancy' \\(known: naive, default, octaves, rtrc, cvvr, paper\\)")
    osgclouds_bench_test(RejectsPhysicsBigAlbedo 2 ARGS physics --albedo 1.5 ERR "--albedo = 1.5 is outside")
    osgclouds_bench_test(RejectsPhysicsZeroAlbedo 2 ARGS physics --albedo 0 ERR "--albedo = 0 is outside")
    osgclouds_bench_test(RejectsPhysicsSunBelowHorizon 2 ARGS physics --sun-elevation -5 ERR "--sun-elevation = -5 is outside")
    osgclouds_bench_test(RejectsPhysicsBadSunAzimuth 2 ARGS physics --sun-azimuth 400 ERR "--sun-azimuth = 400 is outside")
    osgclouds_bench_test(RejectsPhysicsPathsWithTarget 2 ARGS physics --paths 100 --noise-target 0.05 ERR "--noise-target and --paths")
    osgclouds_bench_test(RejectsPhysicsBadNoiseTarget 2 ARGS physics --noise-target 2 ERR "--noise-target = 2 is outside")
    osgclouds_bench_test(RejectsPhysicsSmallMaxPaths 2 ARGS physics --max-paths 10 ERR "--max-paths: 10 is outside")
    osgclouds_bench_test(RejectsPhysicsUnknownMedium 2 ARGS physics --medium fog ERR "--medium: unknown medium 'fog' \\(known: trilinear, piecewise\\)")
    osgclouds_bench_test(RejectsPhysicsSteps 2 ARGS physics --steps 64 ERR "unknown argument '--steps'")
    osgclouds_bench_test(RejectsPhysicsMissingValue 2 ARGS physics --paths ERR "--paths needs a value")
    osgclouds_bench_test(RejectsPhysicsUnknownOption 2 ARGS physics --colour red ERR "unknown argument '--colour'")
    # The whole default suite: every view's tracer noise at most 5 % (minutes; label long).
    set(checks "tracer.noise_target~^0.05|tracer.max_noise<0.05")
    foreach(v 0 1 2 3 4 5)
        list(APPEND checks "views.${v}.tracer_noise<0.05|views.${v}.modes.3.mode=cvvr")
    endforeach()
    string(REPLACE ";" "|" checks "${checks}")
    osgclouds_bench_test(PhysicsSuite 0 ARGS physics --json JSON "${checks}")
    set_tests_properties(Bench.PhysicsSuite PROPERTIES TIMEOUT 3600 LABELS long)
endif()
if(OSGCLOUDS_BUILD_DEMO)
    # The price list on a tiny field, with the image error against the path tracer on physics' small cloud
    # (tiny image settings), without it (--image-paths 0: the image keys stay in every run, as null, so the
    # JSON has one shape; "key=" matches null and fails on an absent key), and bad arguments.
    osgclouds_bench_test(AccuracyTinyJson 0
        ARGS accuracy --nx 24 --ny 24 --nz 8 --directions 1,4 --downsample 1 --repeats 1 --json --quiet
        JSON "command=accuracy|nx=24|nz=8|repeats=1|runs.0.mode=single|runs.0.sampler=-|runs.0.downsample=1|runs.0.relight_ms~^[0-9]|runs.0.error~^[0-9]|runs.0.error_vs_cone~^[0-9]|runs.1.mode=forward|runs.2.mode=cone|runs.2.sampler=uniform|runs.2.directions=1|runs.7.sampler=mixture|runs.7.directions=4|runs.7.error~^[0-9]|summary.single_ms~^[0-9]|image_reference.paths=512|image_reference.width=48|image_reference.height=30")
    osgclouds_bench_test(AccuracyImageErrorJson 0
        ARGS accuracy --nx 24 --ny 24 --nz 8 --directions 1,4 --downsample 1 --repeats 1 --image-paths 8 --image-size 16x10 --json --quiet
        ERR "^$"
        JSON "runs.0.image_error~^[0-9]|runs.0.image_error_minus_noise~^[0-9]|runs.0.image_mean_ratio~^[0-9]|runs.7.image_error~^[0-9]|runs.7.image_mean_ratio~^[0-9]|image_reference.paths=8|image_reference.width=16|image_reference.height=10|image_reference.noise_rel_rmse~^[0-9]|image_reference.ms~^[0-9]|image_reference.cloud_pixels~^[1-9]|image_error_definition~path tracer")
    osgclouds_bench_test(AccuracyImageErrorOffJson 0
        ARGS accuracy --nx 24 --ny 24 --nz 8 --directions 1 --downsample 1 --repeats 1 --image-paths 0 --json --quiet
        JSON "runs.0.error~^[0-9]|runs.0.image_error=|runs.0.image_error_minus_noise=|runs.0.image_mean_ratio=|runs.2.image_error=|image_reference=")
    osgclouds_bench_test(AccuracyTableAndCsv 0
        ARGS accuracy --nx 16 --ny 16 --nz 6 --directions 2 --downsample 1,2 --samplers importance --repeats 1 --image-paths 4 --image-size 12x8 --csv ${CMAKE_CURRENT_BINARY_DIR}/accuracy_tiny.csv
        ERR "accuracy: small cloud, path tracing, all orders 100 %.*accuracy: cone importance N=2 down=2 .* image error [0-9]")
    osgclouds_bench_test(RejectsAccuracyZeroDirections 2 ARGS accuracy --directions 0 ERR "--directions: 0 is outside \\[1, 65536\\]")
    osgclouds_bench_test(RejectsAccuracyBigDownsample 2 ARGS accuracy --downsample 65 ERR "--downsample: 65 is outside \\[1, 64\\]")
    osgclouds_bench_test(RejectsAccuracyUnknownSampler 2 ARGS accuracy --samplers foo ERR "--samplers: unknown sampler 'foo'")
    osgclouds_bench_test(RejectsAccuracyZeroRepeats 2 ARGS accuracy --repeats 0 ERR "--repeats: 0 is outside \\[1, 1000\\]")
    osgclouds_bench_test(RejectsAccuracyHighElevation 2 ARGS accuracy --elevation 100 ERR "--elevation is degrees in \\[-90, 90\\]")
    osgclouds_bench_test(RejectsAccuracyZeroImageWidth 2 ARGS accuracy --image-size 0x3 ERR "--image-size: 0 is outside \\[1, 2048\\]")
    osgclouds_bench_test(RejectsAccuracyImageSizeWithoutX 2 ARGS accuracy --image-size 48 ERR "--image-size: '48' is not WxH")
    osgclouds_bench_test(RejectsAccuracyNegativeImagePaths 2 ARGS accuracy --image-paths -1 ERR "--image-paths: -1 is outside \\[0, 10000000\\]")
endif()
osgclouds_add_test(test_shaders test_shaders.cpp)
# The flattener's edge cases, embedded by the same build step as the library's shaders (under
# osgClouds::shader_fixtures), so that test_shaders can hold the CMake flattening to the C++ one.
osgclouds_embed_shaders(test_shaders "${CMAKE_CURRENT_SOURCE_DIR}/shader_fixtures"
    "${CMAKE_CURRENT_BINARY_DIR}/ShaderFixtures.cpp" NAMESPACE shader_fixtures)
target_include_directories(test_shaders PRIVATE "${PROJECT_SOURCE_DIR}/plugin/osgClouds")
target_compile_definitions(test_shaders PRIVATE OSGCLOUDS_SHADER_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/shader_fixtures")
# A shader whose include is missing fails the build step, naming the file, the line and the include.
add_test(NAME EmbedShaders.MissingIncludeFailsTheBuild
    COMMAND ${CMAKE_COMMAND} "-DSHADER_DIR=${CMAKE_CURRENT_SOURCE_DIR}/shader_fixtures_broken"
            "-DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/ShaderFixturesBroken.cpp" -P "${PROJECT_SOURCE_DIR}/cmake/EmbedShaders.cmake")
set_tests_properties(EmbedShaders.MissingIncludeFailsTheBuild PROPERTIES
    PASS_REGULAR_EXPRESSION "CMake Error.*fixture_broken[.]frag line 2: cannot find the include[^']*'fixture_missing[.]glsl'")
if(OSGCLOUDS_BUILD_DEMO AND TARGET osgclouds_headless)
    # The headless OSMesa harness (demo/headless). osgclouds_headless comes first in the link line so
    # libOSMesa is the first NEEDED entry, and nothing here links libGL (the link trap).
    add_executable(test_headless test_headless.cpp support/NoGLErrors.cpp)
    target_link_libraries(test_headless PRIVATE osgclouds_headless GTest::gtest GTest::gtest_main osgclouds_warnings)
    target_compile_definitions(test_headless PRIVATE OSGCLOUDS_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
    gtest_discover_tests(test_headless DISCOVERY_TIMEOUT 60)

    # osgclouds_check_osmesa_link(<target> [EXPECT <regex>]): a CTest that reads the executable's
    # NEEDED list and fails on libGL or on an OSG library before libOSMesa
    # (tests/check_osmesa_link.cmake); EXPECT replaces the expected "osmesa link ok".
    find_program(OSGCLOUDS_READELF NAMES readelf)
    function(osgclouds_check_osmesa_link target)
        cmake_parse_arguments(L "" "EXPECT" "" ${ARGN})
        if(NOT L_EXPECT)
            set(L_EXPECT "osmesa link ok")
        endif()
        if(OSGCLOUDS_READELF)
            add_test(NAME OSMesaLinkOrder.${target}
                COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:${target}> -DREADELF=${OSGCLOUDS_READELF}
                        -P ${CMAKE_CURRENT_SOURCE_DIR}/check_osmesa_link.cmake)
            set_tests_properties(OSMesaLinkOrder.${target} PROPERTIES PASS_REGULAR_EXPRESSION "${L_EXPECT}")
        else()
            message(WARNING "readelf not found: the OSMesa link-order check of ${target} is not registered")
        endif()
    endfunction()
    osgclouds_check_osmesa_link(test_headless)

    # CloudNode in the headless viewer, held to the CPU view pass. osgclouds_headless first, and
    # libOSMesa named again right after it: the harness is a static archive, whose own dependencies
    # CMake would list after osgClouds, so libOSMesa must be put ahead of libosgClouds explicitly to
    # be the first NEEDED entry (before the libGL that osgClouds' libosg brings in).
    add_executable(test_cloudnode test_cloudnode.cpp test_cloudnode_golden.cpp test_cloudnode_light.cpp
        test_cloudnode_data.cpp test_cloudnode_shadows.cpp test_cloudnode_stress.cpp support/NoGLErrors.cpp)
    target_link_libraries(test_cloudnode PRIVATE osgclouds_headless ${OSGCLOUDS_OSMESA_LIBRARY} osgClouds::osgCloudsReaders osgClouds::osgCloudsReference
        GTest::gtest GTest::gtest_main osgclouds_warnings)
    target_compile_definitions(test_cloudnode PRIVATE OSGCLOUDS_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}" OSGCLOUDS_TEST_DATA_DIR="${OSGCLOUDS_TEST_DATA_DIR}"
        OSGCLOUDS_TEST_OUTPUT_DIR="${CMAKE_CURRENT_BINARY_DIR}")
    target_include_directories(test_cloudnode PRIVATE ${OSGCLOUDS_OSMESA_INCLUDE_DIR})
    gtest_discover_tests(test_cloudnode DISCOVERY_TIMEOUT 60)
    osgclouds_check_osmesa_link(test_cloudnode)
    if(TARGET osgclouds_bench)
        osgclouds_check_osmesa_link(osgclouds_bench)
    endif()

    # The trap sprung on purpose: libGL linked ahead of the harness. The harness must report it
    # (and the link check must catch it); this is the one target here that links libGL. Debian's
    # linker defaults to --as-needed, which drops a libGL nothing before it on the line calls, so
    # it is kept explicitly.
    find_library(OSGCLOUDS_LIBGL_LIBRARY NAMES GL)
    if(OSGCLOUDS_LIBGL_LIBRARY)
        add_executable(test_headless_link_trap test_headless_link_trap.cpp)
        target_link_libraries(test_headless_link_trap PRIVATE
            "-Wl,--push-state,--no-as-needed" ${OSGCLOUDS_LIBGL_LIBRARY} "-Wl,--pop-state" osgclouds_headless
            GTest::gtest GTest::gtest_main osgclouds_warnings)
        gtest_discover_tests(test_headless_link_trap DISCOVERY_TIMEOUT 60)
        osgclouds_check_osmesa_link(test_headless_link_trap EXPECT "-- link trap: libGL[.]so[^ ]* is NEEDED")
        # The same verdict from a path longer than any line CMake leaves unwrapped: the regex
        # must not depend on where the checkout is.
        if(OSGCLOUDS_READELF)
            string(REPEAT "a_directory_name_that_makes_the_path_long_" 6 long_dir)
            add_test(NAME OSMesaLinkOrder.test_headless_link_trap_long_path
                COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:test_headless_link_trap> -DREADELF=${OSGCLOUDS_READELF}
                        -DCOPY_DIR=${CMAKE_CURRENT_BINARY_DIR}/${long_dir}/${long_dir}
                        -P ${CMAKE_CURRENT_SOURCE_DIR}/check_osmesa_link.cmake)
            set_tests_properties(OSMesaLinkOrder.test_headless_link_trap_long_path PROPERTIES
                PASS_REGULAR_EXPRESSION "-- link trap: libGL[.]so[^ ]* is NEEDED")
        endif()
    endif()
endif()
if(TARGET test_glsl_raycast AND COMMAND osgclouds_check_osmesa_link)
    osgclouds_check_osmesa_link(test_glsl_raycast)
endif()

# The flight-trainer demo, headless: frames, summary.json, the effects it ran, bad arguments.
if(TARGET osgclouds-headless)
    function(osgclouds_demo_test name rc)
        cmake_parse_arguments(D "" "ERR;JSON" "ARGS" ${ARGN})
        string(REPLACE ";" "|" args "${D_ARGS}")
        # The windowed osgclouds without a display runs osgclouds-headless itself.
        add_test(NAME Demo.${name} COMMAND ${CMAKE_COMMAND} -E env --unset=DISPLAY ${CMAKE_COMMAND}
            -DBENCH=$<TARGET_FILE:osgclouds> "-DARGS=${args}" -DEXPECT_RC=${rc} "-DEXPECT_ERR=${D_ERR}"
            "-DJSON_CHECKS=${D_JSON}" -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_cli.cmake)
        # One demo at a time: each keeps both cores busy.
        set_tests_properties(Demo.${name} PROPERTIES RESOURCE_LOCK osgclouds_demo)
    endfunction()
    # Each option once (the demo refuses one given twice).
    set(demo_small --size 160x90 --frames 24 --flight-seconds 12 --quiet)
    # 09:00 to 15:00 in Nanjing in June: a morning and a noon frame, the lighting different.
    osgclouds_demo_test(FlightWritesFramesAndSummary 0
        ARGS ${demo_small} --png-every 6 --time 09:00 --sun-speed 0.5 --out ${CMAKE_CURRENT_BINARY_DIR}/demo_flight
        JSON "frames=24|terrain=procedural|gl_errors=0|relights>0|frame_ms_median~^[0-9]|frame_ms_p95~^[0-9]|frame_ms_max~^[0-9]|relight_ms_median~^[0-9]|effects_run.shadows=ON|effects_run.shadow_receivers=1|effects_run.haze=ON|effects_run.sun_lighting=ON|pngs.4=frame_00023.png|lighting_probe.difference>0.02|lighting_probe.dawn_elevation>7.9|lighting_probe.noon_elevation>80|flight.below_layer_frames~^[1-9]|flight.above_layer_frames~^[1-9]")
    # A weather file brings its own ground: HGT (4484-5499 m in the Tibetan sample), not the
    # procedural terrain, under clouds hazed by the same air.
    osgclouds_demo_test(AWeatherFileBringsItsOwnGround 0
        ARGS --size 160x90 --frames 8 --flight-seconds 12 --quiet --png-every 0 --time 10:00
             --volume ${CMAKE_CURRENT_SOURCE_DIR}/data/wrfout_salem_d01_cropped.nc --out ${CMAKE_CURRENT_BINARY_DIR}/demo_wrf
        JSON "terrain=HGT|terrain_m.0>4480|terrain_m.0<4490|terrain_m.1>5490|terrain_m.1<5510|effects_run.haze=ON|gl_errors=0")
    # Nothing receives shadows: the shadow pass never runs. No haze asked for: none.
    osgclouds_demo_test(NoReceiverNoShadowPass 0
        ARGS ${demo_small} --time 10:00 --no-shadows --visibility 0 --png-every 0 --out ${CMAKE_CURRENT_BINARY_DIR}/demo_noshadow
        JSON "effects_run.shadows=OFF|effects_run.shadow_passes=0|effects_run.shadow_receivers=0|effects_run.haze=OFF|gl_errors=0")
    # Night: the sun below the horizon all along, no sun lighting, the sky part only: one dark
    # light (zeros, no sweep) so that the clouds are drawn from the first frames.
    osgclouds_demo_test(NightDoesNoSunLighting 0
        ARGS ${demo_small} --time 23:30 --sun-speed 0 --png-every 0 --out ${CMAKE_CURRENT_BINARY_DIR}/demo_night
        JSON "relights=1|relights_started=1|effects_run.dark_lights=1|effects_run.clouds_drawn_frames~^[1-9]|effects_run.night_frames=24|effects_run.sun_lighting=OFF|effects_run.shadows=OFF|gl_errors=0|lighting_probe.dawn_elevation>7.9|lighting_probe.noon_elevation>80|lighting_probe.difference>0.02")
    # --gif: ImageMagick assembles the written frames.
    osgclouds_demo_test(FlightGif 0
        ARGS --size 96x54 --frames 8 --png-every 2 --time 10:00 --quiet --gif --out ${CMAKE_CURRENT_BINARY_DIR}/demo_gif
        JSON "gif=flight.gif|frames=8|gl_errors=0")
    # The windowed viewer in a virtual X server (Xvfb, GLX on Mesa): it opens its window, flies
    # 120 frames with the clouds lit and closes (normal relight priority here, so that the tests
    # running beside it cannot starve the relight).
    find_program(OSGCLOUDS_XVFB_RUN xvfb-run)
    if(OSGCLOUDS_XVFB_RUN)
        # Under ThreadSanitizer a relight takes ten times as long: more frames for the first light.
        set(window_frames 120)
        if(OSGCLOUDS_SANITIZE MATCHES "thread")
            set(window_frames 1200)
        endif()
        add_test(NAME Demo.WindowUnderXvfb COMMAND ${CMAKE_COMMAND} -DBENCH=${OSGCLOUDS_XVFB_RUN}
            "-DARGS=-a|-s|-screen 0 800x600x24|$<TARGET_FILE:osgclouds>|--frames|${window_frames}|--size|320x180|--time|10:00|--light-priority|normal"
            -DEXPECT_RC=0 "-DJSON_CHECKS=window=ON|frames=${window_frames}|lit=ON|relights>0" -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_cli.cmake)
        set_tests_properties(Demo.WindowUnderXvfb PROPERTIES RESOURCE_LOCK osgclouds_demo)
        if(OSGCLOUDS_SANITIZE MATCHES "address")
            # Mesa's DRI driver is unloaded before the leak check runs, so its allocations have no
            # module left to suppress them by; address and undefined-behaviour checks stay on.
            set_tests_properties(Demo.WindowUnderXvfb PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
        elseif(OSGCLOUDS_SANITIZE MATCHES "thread")
            # The X11 and GLX libraries' own mutex handling (see tests/sanitizers/tsan.supp).
            set_tests_properties(Demo.WindowUnderXvfb PROPERTIES ENVIRONMENT
                "TSAN_OPTIONS=suppressions='${PROJECT_SOURCE_DIR}/tests/sanitizers/tsan.supp':halt_on_error=1:report_mutex_bugs=0")
        endif()
    else()
        add_test(NAME Demo.WindowUnderXvfb COMMAND ${CMAKE_COMMAND} -E false)
        message(WARNING "xvfb-run not found (Debian: xvfb): Demo.WindowUnderXvfb fails")
    endif()
    # A cloud shader override that does not compile: the demo runs to the end, the clouds off,
    # the error (with the compiler's log) in the summary, no GL error.
    add_test(NAME Demo.BrokenShaderOverrideLeavesTheSceneRendering COMMAND ${CMAKE_COMMAND} -E env
        OSG_FILE_PATH=${CMAKE_CURRENT_SOURCE_DIR}/shader_fixtures_gl_broken ${CMAKE_COMMAND}
        -DBENCH=$<TARGET_FILE:osgclouds-headless>
        "-DARGS=--size|96x54|--frames|6|--png-every|0|--quiet|--time|10:00|--out|${CMAKE_CURRENT_BINARY_DIR}/demo_broken"
        -DEXPECT_RC=0 "-DJSON_CHECKS=frames=6|gl_errors=0|clouds_error~failed to compile or link.*this_is_not_declared"
        -P ${CMAKE_CURRENT_SOURCE_DIR}/bench_cli.cmake)
    set_tests_properties(Demo.BrokenShaderOverrideLeavesTheSceneRendering PROPERTIES RESOURCE_LOCK osgclouds_demo)
    osgclouds_demo_test(RejectsBadSize 2 ARGS --headless --size 0x10 ERR "--size: 0 is outside \\[16, 8192\\]")
    osgclouds_demo_test(RejectsNaNLatitude 2 ARGS --headless --lat nan ERR "--lat: 'nan' is not a finite number")
    osgclouds_demo_test(RejectsOptionTwice 2 ARGS --headless --mode default --mode octaves ERR "--mode given more than once")
    osgclouds_demo_test(RejectsUnknownMode 2 ARGS --headless --mode fast ERR "unknown mode 'fast'")
    osgclouds_demo_test(RejectsBadDate 2 ARGS --headless --date 2026-02-30 ERR "day = 30")
    osgclouds_demo_test(RejectsUnknownPlace 2 ARGS --headless --place atlantis ERR "unknown place 'atlantis'")
    osgclouds_demo_test(RejectsUnknownOption 2 ARGS --headless --frobnicate ERR "frobnicate")
    osgclouds_demo_test(MissingVolumeFile 1 ARGS --headless --volume /nonexistent/storm.nc ERR "/nonexistent/storm.nc")
    if(COMMAND osgclouds_check_osmesa_link)
        osgclouds_check_osmesa_link(osgclouds-headless)
    endif()
endif()

# Every shell example of the README, as written, from a directory laid out as a clone: the quick
# ones in the default suite, the demo flights and the full bench render (minutes each) behind the
# label long (scripts/run-tests -L long).
if(OSGCLOUDS_BUILD_DEMO AND TARGET osgclouds-headless)
    foreach(set quick long)
        add_test(NAME Readme.Commands_${set} COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md
            -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBINARY_DIR=${PROJECT_BINARY_DIR}
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/readme_${set} -DSET=${set} "-DPRELOAD=${OSGCLOUDS_SANITIZER_RUNTIME}"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_commands.cmake)
        set_tests_properties(Readme.Commands_${set} PROPERTIES RESOURCE_LOCK osgclouds_demo
            PASS_REGULAR_EXPRESSION "README ${set} commands ok")
    endforeach()
    set_tests_properties(Readme.Commands_quick PROPERTIES TIMEOUT 600)
    set_tests_properties(Readme.Commands_long PROPERTIES TIMEOUT 5400 LABELS long)
endif()

# The fuzz targets, replayed over their seeds and kept findings (tests/fuzz/CMakeLists.txt).
add_subdirectory(fuzz)
