# The documentation's test (label docs): README.md and docs/*.md link only to what exists, show
# examples/quick.json as it is, and show the fits `grainsweep run examples/quick.json` prints now
# (tests/docs/check_docs.py; the demo runs in a temporary directory, about 35 s on 2 idle cores).
find_program(GS_PYTHON3 NAMES python3 REQUIRED)
add_test(NAME DocsLinksSpecAndDemoFigures
         COMMAND ${GS_PYTHON3} ${CMAKE_CURRENT_LIST_DIR}/check_docs.py --root ${PROJECT_SOURCE_DIR}
                 --grainsweep $<TARGET_FILE:grainsweep>)
set_tests_properties(DocsLinksSpecAndDemoFigures PROPERTIES LABELS docs TIMEOUT 1800)
