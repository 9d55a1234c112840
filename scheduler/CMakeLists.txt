# The grainsweep binary and its modules, one folder each. The arrows point one way, as
# scheduler/arrows.txt lists them room by room (tests/unit/arrows_check.py holds every #include to
# it): cli -> api -> service -> executor -> slurm, service -> pool -> graph -> store,
# pool -> runner -> engine, and spec, plan, fit below them.
foreach(module spec plan store graph fit runner pool slurm executor service api cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
