gs_add_gtest(NAME engine_contact_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/engine_contact_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME engine_world_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/engine_world_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME engine_physics_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/engine_physics_test.cpp
             LIBS dem_core LABEL physics TIMEOUT 1800)
gs_add_gtest(NAME engine_golden_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/engine_golden_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME engine_state_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/engine_state_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME lammps_reference_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/lammps_reference_test.cpp
             LIBS dem_core LABEL physics)
target_compile_definitions(lammps_reference_test PRIVATE GS_LAMMPS_DIR="${PROJECT_SOURCE_DIR}/tests/lammps")
gs_add_gtest(NAME energy_drift_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/energy_drift_test.cpp
             LIBS dem_core LABEL physics)
gs_add_gtest(NAME steady_state_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/steady_state_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME engine_wide_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/engine_wide_test.cpp
             LIBS dem_core LABEL unit)
target_include_directories(engine_wide_test PRIVATE ${PROJECT_SOURCE_DIR}/engine/src)
