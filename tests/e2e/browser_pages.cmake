# The status page as a user drives it: web/tests/*.test.mjs (node's test runner) click through
# Debian's Chromium with playwright-core (web/package.json; scripts/setup.sh installs it) against
# `grainsweep serve` processes: the campaign view with the fake runner, the job view with a tiny
# real-engine campaign, the Slurm executor's line on the real cluster, the token prompt of a server whose reads need it, the degraded line, the campaign view's axes,
# colours, fitting windows, S(beta), downloads and moduli (physicist_page), and web/plots.js's
# helpers in node alone (plots). Screenshots of each page land in tests/browser-output/ of the build
# directory. They skip when /usr/bin/chromium is absent.
find_program(GS_NODE NAMES node nodejs)
set(GS_PLAYWRIGHT ${PROJECT_SOURCE_DIR}/web/node_modules/playwright-core/package.json)
if(NOT GS_NODE OR NOT EXISTS ${GS_PLAYWRIGHT})
  # The first command's setup installs the page's library only (npm ci --omit=dev); the test
  # command's `scripts/setup.sh --test` installs the driver too.
  message(WARNING "The browser tests need Node.js and web/node_modules/playwright-core: "
                  "left out (scripts/setup.sh --test, or: cd web && npm ci).")
  return()
endif()
foreach(pair "CampaignViewPlotsCancelResumeWithFakeRunner=campaign_fake"
             "JobViewLoopCyclesAndForceChainsWithRealEngine=job_engine"
             "SlurmExecutorLineSaysWhatFailsAndThenCountsThePilots=executor_slurm"
             "StatusPageAsksForTheTokenAndThenShowsTheCampaigns=read_token"
             "DegradedLineShowsTheHealthReasonsInRed=health_degraded"
             "PhysicistReadsGridFillingLogAxesColoursWindowsQualityDownloads=physicist_page"
             "PlotHelpersTicksLabelsNumbersAndColours=plots")
  string(REPLACE "=" ";" parts ${pair})
  list(GET parts 0 name)
  list(GET parts 1 file)
  add_test(NAME BrowserPages.${name}
           COMMAND ${GS_NODE} --test ${PROJECT_SOURCE_DIR}/web/tests/${file}.test.mjs)
  set_tests_properties(BrowserPages.${name} PROPERTIES LABELS e2e TIMEOUT 400
    SKIP_REGULAR_EXPRESSION "# SKIP" ENVIRONMENT
    "GS_BIN=$<TARGET_FILE:grainsweep>;GS_FAKE_BIN=$<TARGET_FILE:grainsweep-fake>;GS_EXAMPLES=${PROJECT_SOURCE_DIR}/examples;GS_TEST_OUTPUT=${CMAKE_BINARY_DIR}/tests/browser-output")
endforeach()
