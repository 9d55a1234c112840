# The grainsweep binary and its modules, one folder each; the arrows point one way:
# cli -> api -> pool -> runner -> engine, cli -> executor -> slurm, and spec/store/fit below them.
foreach(module spec plan store fit runner pool slurm executor api cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
