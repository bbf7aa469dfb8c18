find_package(GTest REQUIRED)
file(GLOB POSEGEN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(posegen_tests ${POSEGEN_TEST_SOURCES})
target_link_libraries(posegen_tests PRIVATE posegen_core GTest::gtest)
target_compile_definitions(posegen_tests PRIVATE
  POSEGEN_TEST_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data"
  POSEGEN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  POSEGEN_BINARY="$<TARGET_FILE:posegen>")
add_dependencies(posegen_tests posegen)
posegen_reuse_precompiled_headers(posegen_tests)
include(GoogleTest)
gtest_discover_tests(posegen_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)

add_test(NAME browser.report COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/browser-test.sh)
set_tests_properties(browser.report PROPERTIES
  ENVIRONMENT "POSEGEN_BINARY=$<TARGET_FILE:posegen>" SKIP_RETURN_CODE 77 TIMEOUT 180)

# The Python module against the CLI (tests/python/test_module.py), with Debian's python3.
if(TARGET posegen_python)
  foreach(suite module evaluator)
    add_test(NAME python.${suite} COMMAND ${PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_module.py ${suite})
    set_tests_properties(python.${suite} PROPERTIES
      ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:posegen_python>;POSEGEN_BINARY=$<TARGET_FILE:posegen>"
      SKIP_RETURN_CODE 77 TIMEOUT 600)
  endforeach()
endif()

# `cmake --install` and find_package(posegen) from another project (tests/install/check_install.sh).
add_test(NAME install.consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/check_install.sh ${CMAKE_BINARY_DIR})
set_tests_properties(install.consumer PROPERTIES TIMEOUT 600)
if(TARGET posegen_python)
  set_property(TEST install.consumer PROPERTY ENVIRONMENT
               "POSEGEN_INSTALLED_PYTHON_DIR=${CMAKE_INSTALL_LIBDIR}/python${PYTHON_VERSION_MAJOR}.${PYTHON_VERSION_MINOR}/dist-packages")
endif()

# The documentation: no build history in tracked text, every documented command still parses
# (its subcommand, options and files exist), and the README's quick start runs as written.
set(docs_python ${PYTHON_EXECUTABLE})
if(NOT docs_python)
  find_program(docs_python NAMES python3 REQUIRED)
endif()
add_test(NAME docs.no_build_history COMMAND ${docs_python} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_history.py ${CMAKE_SOURCE_DIR})
add_test(NAME docs.commands COMMAND ${docs_python} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_commands.py parse
         ${CMAKE_SOURCE_DIR} $<TARGET_FILE:posegen>)
add_test(NAME docs.quickstart COMMAND ${docs_python} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_commands.py quickstart
         ${CMAKE_SOURCE_DIR} $<TARGET_FILE:posegen> ${CMAKE_CURRENT_BINARY_DIR}/docs-quickstart)
set_tests_properties(docs.no_build_history docs.commands docs.quickstart PROPERTIES TIMEOUT 300)
