# Runs osgclouds_bench once and checks what it did. Variables:
#   BENCH        the executable
#   ARGS         its arguments, separated by '|'
#   EXPECT_RC    the exit status it must return
#   EXPECT_ERR   (optional) a regular expression its standard error must match
#   EXPECT_OUT   (optional) a regular expression its standard output must match
#   REJECT_OUT   (optional) a regular expression its standard output must not match
#   JSON_CHECKS  (optional) '|'-separated "path=value" checks on the JSON it prints, the path
#                in string(JSON GET) form with '.' between members and indices, e.g. bins_deg.2=50;
#                "path~regex" matches instead of comparing; "path>number" and "path<number" compare
#                numerically.
string(REPLACE "|" ";" args "${ARGS}")
execute_process(COMMAND "${BENCH}" ${args} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc STREQUAL "${EXPECT_RC}")
    message(FATAL_ERROR "exit status ${rc}, expected ${EXPECT_RC}\nstdout: ${out}\nstderr: ${err}")
endif()
if(DEFINED EXPECT_ERR AND NOT err MATCHES "${EXPECT_ERR}")
    message(FATAL_ERROR "stderr does not match '${EXPECT_ERR}':\n${err}")
endif()
if(NOT "${EXPECT_OUT}" STREQUAL "" AND NOT out MATCHES "${EXPECT_OUT}")
    message(FATAL_ERROR "stdout does not match '${EXPECT_OUT}':\n${out}")
endif()
if(NOT "${REJECT_OUT}" STREQUAL "" AND out MATCHES "${REJECT_OUT}")
    message(FATAL_ERROR "stdout matches '${REJECT_OUT}' ('${CMAKE_MATCH_0}'):\n${out}")
endif()
if(rc EQUAL 2 AND err MATCHES "Segmentation|Aborted|terminate called")
    message(FATAL_ERROR "crashed: ${err}")
endif()
if(DEFINED JSON_CHECKS)
    string(REPLACE "|" ";" checks "${JSON_CHECKS}")
    foreach(check IN LISTS checks)
        if(check MATCHES "^([^=~<>]+)([=~<>])(.*)$")
            set(path "${CMAKE_MATCH_1}")
            set(op "${CMAKE_MATCH_2}")
            set(want "${CMAKE_MATCH_3}")
        else()
            message(FATAL_ERROR "bad check '${check}'")
        endif()
        string(REPLACE "." ";" members "${path}")
        string(JSON got ERROR_VARIABLE jerr GET "${out}" ${members})
        if(jerr)
            message(FATAL_ERROR "JSON ${path}: ${jerr}\n${out}")
        endif()
        if(op STREQUAL "=" AND NOT got STREQUAL want)
            message(FATAL_ERROR "JSON ${path} = ${got}, expected ${want}")
        elseif(op STREQUAL "~" AND NOT got MATCHES "${want}")
            message(FATAL_ERROR "JSON ${path} = ${got}, expected to match ${want}")
        elseif(op STREQUAL ">" AND NOT got GREATER want)
            message(FATAL_ERROR "JSON ${path} = ${got}, expected more than ${want}")
        elseif(op STREQUAL "<" AND NOT got LESS want)
            message(FATAL_ERROR "JSON ${path} = ${got}, expected less than ${want}")
        endif()
    endforeach()
endif()
message("ok: ${BENCH} ${args}")
