cmake_minimum_required(VERSION 3.20)
project(osgClouds VERSION 0.1.0 LANGUAGES CXX)

# osgClouds: volumetric clouds for OpenSceneGraph (see README.md).

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(OSGCLOUDS_BUILD_TESTS "Build the unit, property and hard-case tests" ON)
option(OSGCLOUDS_BUILD_DEMO "Build the demo and the bench" ON)

find_package(Threads REQUIRED)
find_package(OpenSceneGraph 3.6 REQUIRED COMPONENTS osgDB osgUtil)
find_package(glm REQUIRED)

# OSG as one target: FindOpenSceneGraph gives variables (absolute paths), so the libraries and
# headers it found are wrapped in an imported target here, and the package config makes the same
# target from the host's own find_dependency(OpenSceneGraph): an installed osgClouds links the OSG
# its host finds, not the paths of the machine it was built on.
# (target_link_libraries, so that FindOpenSceneGraph's optimized/debug keywords keep their meaning.)
add_library(osgClouds::OpenSceneGraph INTERFACE IMPORTED)
target_link_libraries(osgClouds::OpenSceneGraph INTERFACE ${OPENSCENEGRAPH_LIBRARIES})
target_include_directories(osgClouds::OpenSceneGraph INTERFACE ${OPENSCENEGRAPH_INCLUDE_DIRS})

# Installed programs and the plugin find libosgClouds relative to themselves (the prefix can be
# moved): bin/ -> lib/, lib/osgPlugins-<version>/ -> lib/. osgclouds_install_rpath(<var> <dir>)
# gives the RPATH of a binary installed in <dir> (relative to the prefix, or absolute).
# osgclouds_install_path(<var> <from> <to>) gives install directory <to> relative to <from>, each
# given relative to the prefix or absolute.
function(osgclouds_install_path var from to)
    foreach(dir from to)
        if(NOT IS_ABSOLUTE "${${dir}}")
            set(${dir} "${CMAKE_INSTALL_PREFIX}/${${dir}}")
        endif()
    endforeach()
    file(RELATIVE_PATH rel "${from}" "${to}")
    set(${var} "${rel}" PARENT_SCOPE)
endfunction()
# osgclouds_shared_library(<target> RPATH <rpath>): one of the kit's shared libraries, built in
# build/lib (the installed layout: OSG_LIBRARY_PATH=build/lib is all a program there needs), named
# osgClouds::<target>, its symbols hidden but for the export macro's, installed into the libdir.
function(osgclouds_shared_library target)
    cmake_parse_arguments(L "" "RPATH" "" ${ARGN})
    set_target_properties(${target} PROPERTIES
        LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/lib"
        INSTALL_RPATH "${L_RPATH}"
        VERSION ${PROJECT_VERSION}
        SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
        CXX_VISIBILITY_PRESET hidden
        VISIBILITY_INLINES_HIDDEN ON
        EXPORT_NAME ${target})
    install(TARGETS ${target} EXPORT osgCloudsTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()
function(osgclouds_install_rpath var dir)
    osgclouds_install_path(rel "${dir}" "${CMAKE_INSTALL_LIBDIR}")
    set(${var} "$ORIGIN/${rel}" PARENT_SCOPE)
endfunction()
osgclouds_install_rpath(CMAKE_INSTALL_RPATH "${CMAKE_INSTALL_BINDIR}")

# Warnings live in an interface target, never as directory-wide flags.
add_library(osgclouds_warnings INTERFACE)
target_compile_options(osgclouds_warnings INTERFACE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor>)

# Sanitizer builds: -DOSGCLOUDS_SANITIZE=address,undefined or -DOSGCLOUDS_SANITIZE=thread.
set(OSGCLOUDS_SANITIZE "" CACHE STRING "Sanitizers for the library, tests and tools (e.g. address,undefined or thread)")
if(OSGCLOUDS_SANITIZE)
    message(STATUS "osgClouds: building with -fsanitize=${OSGCLOUDS_SANITIZE}")
    # A finding stops the process (undefined behaviour too), so a test cannot pass over one.
    target_compile_options(osgclouds_warnings INTERFACE -fsanitize=${OSGCLOUDS_SANITIZE}
        -fno-sanitize-recover=all -fno-omit-frame-pointer)
    target_link_options(osgclouds_warnings INTERFACE -fsanitize=${OSGCLOUDS_SANITIZE} -fno-sanitize-recover=all)
    # Programs we do not build (osgconv) load our instrumented plugin: they need the runtime
    # preloaded, which tests set from this.
    if(OSGCLOUDS_SANITIZE MATCHES "address")
        set(_runtime libasan.so)
    elseif(OSGCLOUDS_SANITIZE MATCHES "thread")
        set(_runtime libtsan.so)
    endif()
    if(_runtime)
        execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=${_runtime}
            OUTPUT_VARIABLE OSGCLOUDS_SANITIZER_RUNTIME OUTPUT_STRIP_TRAILING_WHITESPACE)
    endif()
endif()

# libFuzzer targets of the readers and parsers (clang only; scripts/run-fuzz): every part of the
# kit is built with coverage instrumentation for the fuzzer, under ASan and UBSan.
option(OSGCLOUDS_FUZZ "Build the fuzz targets for libFuzzer (needs clang)" OFF)
if(OSGCLOUDS_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
        message(FATAL_ERROR "OSGCLOUDS_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++)")
    endif()
    target_compile_options(osgclouds_warnings INTERFACE -fsanitize=fuzzer-no-link)
endif()

# Where installed plugins go: OSG looks for them in osgPlugins-<version> next to libosg.
set(OSGCLOUDS_PLUGIN_DIR "${CMAKE_INSTALL_LIBDIR}/osgPlugins-${OPENSCENEGRAPH_VERSION}"
    CACHE STRING "Install directory of the osgdb_clouds plugin, relative to the prefix")
set(OSGCLOUDS_SHADER_DIR "${CMAKE_INSTALL_DATADIR}/osgClouds/shaders")

add_subdirectory(plugin)
if(OSGCLOUDS_BUILD_DEMO)
    add_subdirectory(demo)
endif()
if(OSGCLOUDS_BUILD_TESTS)
    enable_testing()
    add_subdirectory(tests)
elseif(OSGCLOUDS_FUZZ)
    add_subdirectory(tests/fuzz)
endif()

# Package config so that find_package(osgClouds) works for a user's project.
set(OSGCLOUDS_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/osgClouds")
install(EXPORT osgCloudsTargets NAMESPACE osgClouds:: DESTINATION "${OSGCLOUDS_CMAKE_DIR}")
configure_package_config_file(cmake/osgCloudsConfig.cmake.in
    "${CMAKE_CURRENT_BINARY_DIR}/osgCloudsConfig.cmake"
    INSTALL_DESTINATION "${OSGCLOUDS_CMAKE_DIR}"
    PATH_VARS OSGCLOUDS_PLUGIN_DIR OSGCLOUDS_SHADER_DIR)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/osgCloudsConfigVersion.cmake"
    COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/osgCloudsConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/osgCloudsConfigVersion.cmake"
        DESTINATION "${OSGCLOUDS_CMAKE_DIR}")
