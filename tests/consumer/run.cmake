# Installs the build tree into a fresh prefix, then configures, builds and runs the consumer
# project against it, and runs the installed programs, all with no LD_LIBRARY_PATH and no
# OSG_LIBRARY_PATH: what they need they find from their RPATH and beside the library.
# Variables: BUILD_DIR, SOURCE_DIR, WORK_DIR, SANITIZE, OSGCONV (optional), PRELOAD (a sanitizer
# runtime for osgconv, optional).
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
unset(ENV{LD_LIBRARY_PATH})
unset(ENV{OSG_LIBRARY_PATH})
# A sanitizer build of the kit needs the consumer built with the same runtime.
set(sanitize "")
if(SANITIZE)
    set(sanitize "-DCMAKE_CXX_FLAGS=-fsanitize=${SANITIZE}" "-DCMAKE_EXE_LINKER_FLAGS=-fsanitize=${SANITIZE}")
endif()
function(run)
    execute_process(COMMAND ${ARGV} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
    message("${out}")
    if(NOT rc EQUAL 0)
        message(FATAL_ERROR "failed (${rc}): ${ARGV}\n${out}\n${err}")
    endif()
    set(last_output "${out}" PARENT_SCOPE)
endfunction()
set(prefix "${WORK_DIR}/prefix")
run(${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
run(${CMAKE_COMMAND} -S "${SOURCE_DIR}" -B "${WORK_DIR}/build" "-DCMAKE_PREFIX_PATH=${prefix}"
    -DCMAKE_BUILD_TYPE=Release ${sanitize})
run(${CMAKE_COMMAND} --build "${WORK_DIR}/build")
# The exported targets name no absolute OSG library path of this machine.
file(GLOB targets "${prefix}/lib*/cmake/osgClouds/osgCloudsTargets.cmake")
file(READ "${targets}" exported)
if(exported MATCHES "libosg[A-Za-z]*[.]so")
    message(FATAL_ERROR "${targets} hard-codes OSG libraries:\n${exported}")
endif()
execute_process(COMMAND "${WORK_DIR}/build/consumer" WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE rc
    OUTPUT_VARIABLE out ERROR_VARIABLE err)
message("${out}")
if(NOT rc EQUAL 0)
    message(FATAL_ERROR "the consumer failed (${rc}):\n${out}\n${err}")
endif()
# The installed programs, from another directory.
run("${prefix}/bin/osgclouds_bench" info procedural.clouds --json)
if(NOT last_output MATCHES "\"nx\": *400")
    message(FATAL_ERROR "the installed bench did not read procedural.clouds through the installed plugin")
endif()
run("${prefix}/bin/osgclouds" --headless --size 64x36 --frames 2 --png-every 0 --quiet --out "${WORK_DIR}/demo")
# osgconv (OSG's own) with OSG_LIBRARY_PATH alone finds the plugin, and the plugin its library.
if(OSGCONV)
    file(GLOB plugin_dir LIST_DIRECTORIES true "${prefix}/lib*/osgPlugins-*")
    get_filename_component(plugin_parent "${plugin_dir}" DIRECTORY)
    set(ENV{OSG_LIBRARY_PATH} "${plugin_parent}")
    # A sanitizer build: osgconv loads the instrumented plugin, so it gets the runtime preloaded.
    if(PRELOAD)
        set(ENV{LD_PRELOAD} "${PRELOAD}")
    endif()
    run("${OSGCONV}" -O "nx=20 ny=20 nz=5" procedural.clouds "${WORK_DIR}/procedural.osgt")
    run("${OSGCONV}" "${WORK_DIR}/procedural.osgt" "${WORK_DIR}/procedural.osgb")
    unset(ENV{LD_PRELOAD})
    unset(ENV{OSG_LIBRARY_PATH})
endif()
message("installed kit ok")
