# Every Catch2 TEST_CASE is registered with CTest through catch_discover_tests.
add_subdirectory(support)

# sb_add_test(<name> SOURCES <files...> LIBS <targets...>)
function(sb_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE sb_test_main ${ARG_LIBS} sb::warnings)
  catch_discover_tests(${name}
    TEST_PREFIX "${name}:"
    WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
    PROPERTIES ENVIRONMENT "SB_TEST_DATA=${CMAKE_CURRENT_SOURCE_DIR}/data")
endfunction()

add_subdirectory(unit)
