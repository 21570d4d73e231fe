# The osgconv round trip of a CloudNode, with the real osgconv binary: SOURCE (a .clouds name) is
# converted to OUT (.osgt or .osgb) through the osgdb_clouds plugin, then osgclouds_bench info reads
# the source and the converted file and their volume statistics must be equal. Variables:
#   OSGCONV  the osgconv executable      BENCH   osgclouds_bench
#   PLUGIN_DIR  the directory holding osgPlugins-<version>/   LIB_DIR  libosgClouds's directory
#   SOURCE   what osgconv reads           PLAIN   the same source for info (without .clouds)
#   OUT      the file osgconv writes      PRELOAD  a sanitizer runtime for osgconv (optional)
set(ENV{OSG_LIBRARY_PATH} "${PLUGIN_DIR}")
set(ENV{LD_LIBRARY_PATH} "${LIB_DIR}:$ENV{LD_LIBRARY_PATH}")
set(ENV{OSG_NOTIFY_LEVEL} "WARN")
file(REMOVE "${OUT}")
# A sanitizer build: osgconv (not built by us) loads our instrumented plugin, so it gets the
# runtime preloaded (osgconv only, not this cmake).
if(PRELOAD)
    set(ENV{LD_PRELOAD} "${PRELOAD}")
endif()
execute_process(COMMAND "${OSGCONV}" "${SOURCE}" "${OUT}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
unset(ENV{LD_PRELOAD})
if(NOT rc EQUAL 0 OR NOT EXISTS "${OUT}")
    message(FATAL_ERROR "osgconv ${SOURCE} ${OUT}: exit status ${rc}\nstdout: ${out}\nstderr: ${err}")
endif()
foreach(file IN ITEMS "${PLAIN}" "${OUT}")
    execute_process(COMMAND "${BENCH}" info "${file}" --json RESULT_VARIABLE rc OUTPUT_VARIABLE json ERROR_VARIABLE err)
    if(NOT rc EQUAL 0)
        message(FATAL_ERROR "osgclouds_bench info ${file}: exit status ${rc}\n${err}")
    endif()
    set(stats "")
    foreach(key IN ITEMS nx ny nz extent_m z_range_m max_extinction cloudy_columns column_optical_depth)
        string(JSON value GET "${json}" ${key})
        string(APPEND stats "${key}=${value} ")
    endforeach()
    list(APPEND all "${stats}")
endforeach()
list(GET all 0 before)
list(GET all 1 after)
if(NOT before STREQUAL after)
    message(FATAL_ERROR "the converted volume differs:\n  source: ${before}\n  ${OUT}: ${after}")
endif()
message(STATUS "round trip equal: ${after}")
