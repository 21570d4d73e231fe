# The link trap (shared/docs/DESIGN.md), checked on a finished executable:
#   cmake -DEXE=<executable> -DREADELF=<readelf> -P check_osmesa_link.cmake
# Passes when the executable's NEEDED list has libOSMesa, has no libGL, and names libOSMesa before
# any OSG library (libosg needs libGL.so.1 itself; breadth-first lookup then reaches libOSMesa's
# gl* symbols first). Prints the NEEDED list either way.
# The verdict is a STATUS line that names libraries only ("osmesa link ok: ...", "link trap: ..."):
# CMake wraps an error message's lines, so a path in it (a long checkout) would break a regex on it.
# -DCOPY_DIR=<dir> checks a copy of the executable made there first (the tests give a long path).

if(NOT EXE OR NOT READELF)
    message(FATAL_ERROR "usage: cmake -DEXE=<executable> -DREADELF=<readelf> -P check_osmesa_link.cmake")
endif()
if(COPY_DIR)
    file(MAKE_DIRECTORY "${COPY_DIR}")
    get_filename_component(exe_name "${EXE}" NAME)
    file(COPY_FILE "${EXE}" "${COPY_DIR}/${exe_name}")
    set(EXE "${COPY_DIR}/${exe_name}")
endif()
execute_process(COMMAND ${READELF} -d ${EXE} OUTPUT_VARIABLE dynamic RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${READELF} -d ${EXE} failed (${rc})")
endif()

string(REGEX MATCHALL "\\(NEEDED\\)[^\n]*\\[[^]\n]*\\]" entries "${dynamic}")
set(needed "")
foreach(entry IN LISTS entries)
    string(REGEX REPLACE ".*\\[([^]]*)\\]" "\\1" name "${entry}")
    list(APPEND needed "${name}")
endforeach()
string(REPLACE ";" " " shown "${needed}")
message(STATUS "NEEDED of ${EXE}: ${shown}")

set(osmesa -1)
set(first_osg -1)
set(index 0)
foreach(name IN LISTS needed)
    if(name MATCHES "^libGL\\.so")
        message(STATUS "link trap: ${name} is NEEDED")
        message(FATAL_ERROR "${EXE} links ${name}; link libOSMesa and never libGL (no OpenGL::GL)")
    endif()
    if(name MATCHES "^libOSMesa\\.so" AND osmesa EQUAL -1)
        set(osmesa ${index})
    endif()
    if(name MATCHES "^libosg[A-Za-z]*\\.so" AND first_osg EQUAL -1)
        set(first_osg ${index})
    endif()
    math(EXPR index "${index} + 1")
endforeach()

if(osmesa EQUAL -1)
    message(STATUS "link trap: libOSMesa is not NEEDED")
    message(FATAL_ERROR "${EXE} does not link libOSMesa directly")
endif()
if(NOT first_osg EQUAL -1 AND first_osg LESS osmesa)
    message(STATUS "link trap: an OSG library is NEEDED before libOSMesa")
    message(FATAL_ERROR "${EXE} names an OSG library before libOSMesa; list osgclouds_headless first")
endif()
message(STATUS "osmesa link ok: libOSMesa is NEEDED entry ${osmesa}, no libGL")
