# The readers: libosgCloudsReaders (WRF through netCDF, OpenVDB through its reader process, any
# volume file by name) and osgclouds_vdb_reader, the one program that links OpenVDB. The node kit
# (libosgClouds) links neither.

# Where the reader process is installed, and that directory seen from the library's (the build
# tree mirrors it: build/lib/<that>).
set(OSGCLOUDS_LIBEXEC_DIR "${CMAKE_INSTALL_LIBEXECDIR}/osgClouds"
    CACHE STRING "Install directory of osgclouds_vdb_reader, relative to the prefix")
osgclouds_install_path(OSGCLOUDS_VDB_READER_FROM_LIB "${CMAKE_INSTALL_LIBDIR}" "${OSGCLOUDS_LIBEXEC_DIR}")

# netCDF (Debian: libnetcdf-dev) for the WRF reader; a private dependency of the library.
find_library(OSGCLOUDS_NETCDF_LIBRARY NAMES netcdf REQUIRED)
find_path(OSGCLOUDS_NETCDF_INCLUDE_DIR netcdf.h REQUIRED)

# The OpenVDB reader's request and answer, in the library and in the reader process.
add_library(osgclouds_vdb_answer OBJECT VdbAnswer.cpp)
target_link_libraries(osgclouds_vdb_answer PRIVATE osgClouds::osgClouds osgclouds_warnings)

add_library(osgCloudsReaders SHARED
    WrfReader.cpp
    WrfPlacement.cpp
    NetcdfGuard.cpp
    VdbReader.cpp
    ChildProcess.cpp
    VolumeFile.cpp
    $<TARGET_OBJECTS:osgclouds_vdb_answer>
)
add_library(osgClouds::osgCloudsReaders ALIAS osgCloudsReaders)
target_compile_definitions(osgCloudsReaders PRIVATE OSGCLOUDS_READERS_LIBRARY
    OSGCLOUDS_VDB_READER_FROM_LIB="${OSGCLOUDS_VDB_READER_FROM_LIB}")
# The node kit's private number formatter ("common/Format.h").
target_include_directories(osgCloudsReaders PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/../osgClouds"
    ${OSGCLOUDS_NETCDF_INCLUDE_DIR})
target_link_libraries(osgCloudsReaders
    PUBLIC osgClouds::osgClouds
    PRIVATE ${OSGCLOUDS_NETCDF_LIBRARY} $<BUILD_INTERFACE:osgclouds_warnings>)
osgclouds_shared_library(osgCloudsReaders RPATH "$ORIGIN")

# OpenVDB (Debian: libopenvdb-dev, whose headers also need libboost-dev), in the reader process
# and the fuzz target only. Its headers use Imath's half and TBB, whose libraries must be named at
# link time.
find_path(OSGCLOUDS_OPENVDB_INCLUDE_DIR openvdb/openvdb.h REQUIRED)
find_library(OSGCLOUDS_OPENVDB_LIBRARY NAMES openvdb REQUIRED)
find_library(OSGCLOUDS_TBB_LIBRARY NAMES tbb REQUIRED)
find_library(OSGCLOUDS_IMATH_LIBRARY NAMES Imath Imath-3_1 REQUIRED)
add_library(osgclouds_vdb_grid STATIC VdbGrid.cpp $<TARGET_OBJECTS:osgclouds_vdb_answer>)
target_include_directories(osgclouds_vdb_grid PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}"
    PRIVATE ${OSGCLOUDS_OPENVDB_INCLUDE_DIR})
target_link_libraries(osgclouds_vdb_grid
    PUBLIC osgClouds::osgClouds
    PRIVATE ${OSGCLOUDS_OPENVDB_LIBRARY} ${OSGCLOUDS_TBB_LIBRARY} ${OSGCLOUDS_IMATH_LIBRARY} osgclouds_warnings)
if(OSGCLOUDS_SANITIZE MATCHES "undefined")
    # TBB's headers (through OpenVDB's) break an alignment rule of their own: this file recovers
    # from those two checks so that tests/sanitizers/ubsan.supp can name TBB's header alone.
    set_source_files_properties(VdbGrid.cpp PROPERTIES COMPILE_OPTIONS "-fsanitize-recover=alignment,vptr")
endif()

add_executable(osgclouds_vdb_reader osgclouds_vdb_reader.cpp)
target_link_libraries(osgclouds_vdb_reader PRIVATE osgclouds_vdb_grid osgclouds_warnings)
osgclouds_install_rpath(vdb_reader_rpath "${OSGCLOUDS_LIBEXEC_DIR}")
set_target_properties(osgclouds_vdb_reader PROPERTIES
    RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/lib/${OSGCLOUDS_VDB_READER_FROM_LIB}"
    INSTALL_RPATH "${vdb_reader_rpath}")

install(TARGETS osgclouds_vdb_reader RUNTIME DESTINATION ${OSGCLOUDS_LIBEXEC_DIR})
