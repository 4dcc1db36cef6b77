# Every Catch2 TEST_CASE is registered with CTest through catch_discover_tests.
add_subdirectory(support)

# Every test has a time limit that a hang cannot outlast. The limits are an
# order of magnitude above the slowest test of each build (release: about
# 7 s; the sanitized build runs several times slower, and the aarch64 build
# runs under qemu-user), so only a hang meets them.
if(CMAKE_CROSSCOMPILING)
  set(SB_TEST_TIMEOUT_S 900)
elseif(SUTUREBOX_SANITIZE)
  set(SB_TEST_TIMEOUT_S 600)
else()
  set(SB_TEST_TIMEOUT_S 120)
endif()

# sb_add_test(<name> SOURCES <files...> LIBS <targets...>)
#
# `-w NoTests`: a CTest entry whose filter matches no test case fails
# (Catch2 v2 otherwise prints "No test cases matched" and exits 0). A test
# case's name is its CTest name and its filter; tools/check-ctest-entries.py
# checks that every entry selects exactly the test case it names.
function(sb_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE sb_test_main ${ARG_LIBS} sb::warnings)
  catch_discover_tests(${name}
    TEST_PREFIX "${name}:"
    EXTRA_ARGS -w NoTests
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}/tests
    PROPERTIES ENVIRONMENT "SB_TEST_DATA=${PROJECT_SOURCE_DIR}/tests/data"
               TIMEOUT ${SB_TEST_TIMEOUT_S})
endfunction()

add_subdirectory(unit)

if(SUTUREBOX_WITH_OPENCV)
  add_subdirectory(cli)
  add_subdirectory(kernel)
endif()
