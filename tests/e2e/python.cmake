# python/grainsweep (the Python client), with Python's unittest: the tables and the HTTP client
# alone (unit), `pip install` of the package into a temporary directory, and the client against
# real binaries (e2e): a database file of grainsweep-fake and grainsweep runs, and a serve of
# each on a free loopback port. The tests import python/ from this source tree (PYTHONPATH), not
# an installed copy, so that they test this checkout whatever the machine has installed.
# Debian's interpreter, with its python3-pandas and python3-h5py (scripts/setup.sh): the first
# python3 on PATH may be another one without them.
set(GS_PYTHON /usr/bin/python3 CACHE FILEPATH "The Python of the Python client's tests")
set(gs_python_env
    "PYTHONPATH=${PROJECT_SOURCE_DIR}/python:${PROJECT_SOURCE_DIR}/python/tests"
    PYTHONDONTWRITEBYTECODE=1)
function(gs_add_python_test name module label timeout)
  add_test(NAME ${name} COMMAND ${GS_PYTHON} -m unittest -v ${module})
  set_tests_properties(${name} PROPERTIES LABELS ${label} TIMEOUT ${timeout}
                       ENVIRONMENT "${gs_python_env};${ARGN}")
endfunction()
if(NOT GS_TSAN)  # no thread of ours to check there (tests/CMakeLists.txt, GS_TSAN_TESTS)
  gs_add_python_test(Python.Tables test_tables unit 60)
  gs_add_python_test(Python.HttpClient test_http unit 60)
endif()
gs_add_python_test(Python.PipInstall test_install e2e 300)
gs_add_python_test(Python.ClientAgainstServeAndDatabase test_client_e2e e2e 300
                   GRAINSWEEP_BIN=$<TARGET_FILE:grainsweep>
                   GRAINSWEEP_FAKE_BIN=$<TARGET_FILE:grainsweep-fake>)
