# Runs the README's shell examples as written, in the README's order, from a directory laid out as
# the top of a clone (tests/ and build/ linked there), so every file they name must exist:
#   cmake -DREADME=<README.md> -DSOURCE_DIR=<clone> -DBINARY_DIR=<build tree> -DWORK=<dir>
#         -DSET=quick|long [-DPRELOAD=<sanitizer runtime for OSG's own programs>] -P readme_commands.cmake
# The examples are the indented lines that start with build/, osgviewer or osgconv. SET=quick
# runs the ones that end in seconds; SET=long the demo flights (360 frames each), the full
# bench render and the physics suite, minutes each (ctest -L long). scripts/ lines are not run here: CI runs
# scripts/run-tests and scripts/run-sanitized itself, and run-main, run-bench and run-fuzz are
# the long jobs they name. osgviewer runs under xvfb-run and passes when it is still showing the
# scene after 20 s (it exits at once when it loads nothing).
cmake_minimum_required(VERSION 3.20) # quoted strings are strings in if() (CMP0054)
file(STRINGS "${README}" lines)
file(REMOVE_RECURSE "${WORK}")
file(MAKE_DIRECTORY "${WORK}")
file(CREATE_LINK "${SOURCE_DIR}/tests" "${WORK}/tests" SYMBOLIC)
file(CREATE_LINK "${BINARY_DIR}" "${WORK}/build" SYMBOLIC)
set(ENV{OSG_LIBRARY_PATH} "${BINARY_DIR}/lib")
unset(ENV{DISPLAY})
set(ran 0)
set(skipped 0)
foreach(line IN LISTS lines)
    if(NOT line MATCHES "^    (build/|osgviewer |osgconv |scripts/)")
        continue()
    endif()
    string(REGEX REPLACE "^    " "" command "${line}")
    string(REGEX REPLACE "[ ]+#.*$" "" command "${command}")
    if(command MATCHES "^scripts/")
        math(EXPR skipped "${skipped} + 1")
        continue()
    endif()
    set(is_long FALSE)
    if((command MATCHES "^build/demo/osgclouds( |$)" AND NOT command MATCHES "--write-terrain")
       OR command MATCHES "osgclouds_bench (render|physics)")
        set(is_long TRUE)
    endif()
    if((SET STREQUAL "long" AND NOT is_long) OR (NOT SET STREQUAL "long" AND is_long))
        continue()
    endif()
    set(shell "${command}")
    set(preload "")
    if(PRELOAD AND command MATCHES "^(osgviewer|osgconv) ")
        set(preload "LD_PRELOAD=${PRELOAD} ")
    endif()
    if(command MATCHES "^osgviewer ")
        # timeout inside xvfb-run, so that xvfb-run itself stops its X server. A server number
        # of its own (from the shell's pid): a server just stopped on the first free number can
        # remove the socket of the next one started there.
        set(shell "xvfb-run -a -n $(( $$ % 500 + 200 )) -s '-screen 0 640x480x24' env ${preload}timeout 20 ${command}")
    elseif(preload)
        set(shell "env ${preload}${command}")
    endif()
    message(STATUS "README: ${command}")
    # A virtual X server that did not come up in time (xvfb-run races a server that is still
    # shutting down) is not the command's failure: tried again, up to three times.
    foreach(attempt 1 2 3)
        execute_process(COMMAND sh -c "${shell}" WORKING_DIRECTORY "${WORK}" RESULT_VARIABLE rc
            OUTPUT_VARIABLE out ERROR_VARIABLE err)
        if(NOT "${out}${err}" MATCHES "Unable to open display")
            break()
        endif()
        message(STATUS "README: the X server did not come up (attempt ${attempt})")
        execute_process(COMMAND ${CMAKE_COMMAND} -E sleep 2)
    endforeach()
    if(command MATCHES "^osgviewer ")
        if(NOT rc EQUAL 124 OR "${out}${err}" MATCHES "No data loaded|not found|cannot|Error")
            message(FATAL_ERROR "README: ${command}: exit status ${rc} (expected to be still viewing after 20 s)\n${out}\n${err}")
        endif()
    elseif(NOT rc EQUAL 0)
        message(FATAL_ERROR "README: ${command}: exit status ${rc}\n${out}\n${err}")
    elseif(command MATCHES "^osgconv " AND NOT "${out}${err}" MATCHES "Data written to")
        # osgconv exits 0 when its write fails.
        message(FATAL_ERROR "README: ${command}: nothing written\n${out}\n${err}")
    endif()
    math(EXPR ran "${ran} + 1")
endforeach()
if(ran EQUAL 0)
    message(FATAL_ERROR "README: no ${SET} command found in ${README}")
endif()
message(STATUS "README ${SET} commands ok: ${ran} ran, ${skipped} scripts/ lines left to CI")
