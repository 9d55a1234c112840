# gs_cli: the subcommands, shared by the grainsweep binary (build/<preset>/grainsweep, with the
# engine) and test binaries that inject another job runner (tests/common/fake_main.cpp).
add_library(gs_cli STATIC cli.cpp cmd_simulate.cpp cmd_bench.cpp cmd_fit.cpp cmd_run.cpp cmd_serve.cpp
                          cmd_submit.cpp cmd_status.cpp cmd_control.cpp cmd_fits.cpp
                          campaigns.cpp watch.cpp
                          cmd_verify.cpp cmd_worker.cpp
                          executor_options.cpp cmd_export.cpp cmd_extend.cpp shared.cpp
                          cmd_export_packing.cpp cmd_plan.cpp cmd_figures.cpp)
target_include_directories(gs_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_compile_definitions(gs_cli PRIVATE GS_VERSION="${PROJECT_VERSION}")
# Where `grainsweep figures` finds scripts/figures.py: installed, or in this source tree.
include(GNUInstallDirs)
set_source_files_properties(cmd_figures.cpp PROPERTIES COMPILE_DEFINITIONS
  "GS_FIGURES_SOURCE_SCRIPT=\"${PROJECT_SOURCE_DIR}/scripts/figures.py\";GS_FIGURES_INSTALLED_SCRIPT=\"${CMAKE_INSTALL_FULL_DATADIR}/grainsweep/figures.py\"")
target_link_libraries(gs_cli PUBLIC gs_api gs_service gs_executor gs_pool gs_store gs_spec gs_fit gs_runner gs_plan CLI11::CLI11
                                    Threads::Threads PRIVATE gs_options)

add_executable(grainsweep main.cpp)
target_link_libraries(grainsweep PRIVATE gs_cli gs_options)
set_target_properties(grainsweep PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
install(TARGETS grainsweep RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/figures.py DESTINATION ${CMAKE_INSTALL_DATADIR}/grainsweep)
