# The grainsweep binary and its modules, one folder each; the arrows point one way:
# cli -> api -> service -> pool -> runner -> engine, cli -> executor -> slurm (the executor beside
# the pool, under the service), and spec/plan/store/fit below them.
foreach(module spec plan store graph fit runner pool slurm executor service api cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
