# Every Catch2 TEST_CASE is registered with CTest through catch_discover_tests.
add_subdirectory(support)

# sb_add_test(<name> SOURCES <files...> LIBS <targets...>)
function(sb_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE sb_test_main ${ARG_LIBS} sb::warnings)
  catch_discover_tests(${name}
    TEST_PREFIX "${name}:"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/tests
    PROPERTIES ENVIRONMENT "SB_TEST_DATA=${PROJECT_SOURCE_DIR}/tests/data")
endfunction()

add_subdirectory(unit)

if(SUTUREBOX_WITH_OPENCV)
  add_subdirectory(cli)
  add_subdirectory(kernel)
endif()
