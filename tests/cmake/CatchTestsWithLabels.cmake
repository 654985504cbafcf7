# Run after a test executable is built (tests/CMakeLists.txt, lipbench_discover_tests): writes the
# ctest script that registers each Catch2 test case as one ctest test, as Catch2's own
# CatchAddTests.cmake does, and in addition gives every test the labels <executable> plus its Catch
# tags (Catch2 2.13's catch_discover_tests has no ADD_TAGS_AS_LABELS), so `ctest -L runner` or
# `ctest -L interrupt` selects by tag. Tags starting with '.' or '!' are Catch's own and not labels.
# Inputs (-D): TEST_TARGET, TEST_EXECUTABLE, TEST_WORKING_DIR, TEST_SPEC, TEST_EXTRA_ARGS,
# TEST_PROPERTIES, CTEST_FILE.

function(add_command NAME)  # one ctest command, every argument bracket-quoted when needed
  set(args "")
  math(EXPR last "${ARGC} - 1")
  foreach(n RANGE 1 ${last})
    set(arg "${ARGV${n}}")
    if(arg MATCHES "[^-./:a-zA-Z0-9_]")
      string(APPEND args " [==[${arg}]==]")
    else()
      string(APPEND args " ${arg}")
    endif()
  endforeach()
  set(script "${script}${NAME}(${args})\n" PARENT_SCOPE)
endfunction()

function(list_names out)  # test case names matching ${ARGN}
  execute_process(COMMAND "${TEST_EXECUTABLE}" ${ARGN} --list-test-names-only
                  OUTPUT_VARIABLE text RESULT_VARIABLE rc WORKING_DIRECTORY "${TEST_WORKING_DIR}")
  if(rc LESS 0 OR NOT rc MATCHES "^[0-9]+$")
    message(FATAL_ERROR "${TEST_EXECUTABLE} --list-test-names-only failed: ${rc}\n${text}")
  endif()
  string(REPLACE "\n" ";" lines "${text}")
  set(names "")
  foreach(line IN LISTS lines)
    if(NOT line STREQUAL "")
      list(APPEND names "${line}")
    endif()
  endforeach()
  set(${out} "${names}" PARENT_SCOPE)
endfunction()

if(NOT EXISTS "${TEST_EXECUTABLE}")
  message(FATAL_ERROR "Specified test executable '${TEST_EXECUTABLE}' does not exist")
endif()
set(spec ${TEST_SPEC})
list_names(tests ${spec})
list(LENGTH tests n_tests)
if(n_tests EQUAL 0)
  message(FATAL_ERROR "${TEST_EXECUTABLE} holds no test case (spec '${spec}')")
endif()

# Tags: "  <count>  [tag]" lines of --list-tags; the test cases of each from a listing of "[tag]".
execute_process(COMMAND "${TEST_EXECUTABLE}" --list-tags OUTPUT_VARIABLE tag_text WORKING_DIRECTORY "${TEST_WORKING_DIR}")
string(REPLACE "\n" ";" tag_lines "${tag_text}")
foreach(line IN LISTS tag_lines)
  if(line MATCHES "^ +[0-9]+ +\\[([^].!][^]]*)\\]$")
    set(tag "${CMAKE_MATCH_1}")
    list_names(tagged "[${tag}]")
    foreach(t IN LISTS tagged)
      string(SHA1 key "${t}")
      list(APPEND "labels_${key}" "${tag}")
    endforeach()
  endif()
endforeach()

set(script "")
foreach(test IN LISTS tests)
  set(name "${test}")
  foreach(char , [ ])  # characters a Catch test spec would parse
    string(REPLACE "${char}" "\\${char}" name "${name}")
  endforeach()
  string(SHA1 key "${test}")
  set(labels "${TEST_TARGET}" ${labels_${key}})
  add_command(add_test "${test}" "${TEST_EXECUTABLE}" "${name}" ${TEST_EXTRA_ARGS})
  add_command(set_tests_properties "${test}" PROPERTIES WORKING_DIRECTORY "${TEST_WORKING_DIR}" ${TEST_PROPERTIES}
              LABELS "${labels}")
endforeach()
file(WRITE "${CTEST_FILE}" "${script}")
