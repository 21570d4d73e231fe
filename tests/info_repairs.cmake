# osgclouds_bench info on a WRF file with repaired values (test_wrf writes it: one NaN, one
# negative and two implausible mixing ratios): one count of what was repaired, not "0 values
# repaired" beside the reader's counts. Variables: TEST_WRF, BENCH, FILE.
execute_process(COMMAND "${TEST_WRF}" --gtest_filter=WrfReader.RealFileQuirksAreHandledAndCounted
    RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
if(NOT rc EQUAL 0 OR NOT EXISTS "${FILE}")
    message(FATAL_ERROR "test_wrf did not write ${FILE} (${rc})")
endif()
execute_process(COMMAND "${BENCH}" info "${FILE}" RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}")
if(NOT rc EQUAL 0)
    message(FATAL_ERROR "info failed (${rc}): ${err}")
endif()
if(NOT out MATCHES "\n4 values repaired in all\n")
    message(FATAL_ERROR "info does not count the 4 repaired values once")
endif()
execute_process(COMMAND "${BENCH}" info "${FILE}" --json RESULT_VARIABLE rc OUTPUT_VARIABLE json)
string(JSON repaired GET "${json}" repaired)
if(NOT repaired EQUAL 4)
    message(FATAL_ERROR "info --json: repaired = ${repaired}, expected 4")
endif()
message(STATUS "info repairs ok")
