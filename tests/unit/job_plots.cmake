# What the status page draws of a job: job.h5 read back (runner/job_plots.h), and the routes
# that serve it and the embedded charting library.
gs_add_gtest(NAME job_plots_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/job_plots_test.cpp
             LIBS gs_runner LABEL unit TIMEOUT 60)
gs_add_gtest(NAME api_job_files_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/api_job_files_test.cpp
             LIBS gs_api PkgConfig::HTTPLIB LABEL unit TIMEOUT 60)
