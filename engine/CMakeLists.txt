# dem_core: the DEM engine (no SQLite, no HTTP, no threads, no HDF5); it uses gs_base only.
# dem_io: HDF5 output of engine data (links HDF5; dem_core never does).
set(DEM_CORE_SOURCES
  src/version.cpp
  src/world.cpp
  src/pair_kernel.cpp
  src/state_image.cpp
  src/neighbor_list.cpp
  src/scenes.cpp
  src/protocol.cpp
  src/moduli.cpp
  src/angular.cpp
  src/lammps_data.cpp
  src/lammps_start.cpp
  src/steady_state.cpp
)
add_library(dem_core STATIC ${DEM_CORE_SOURCES})
target_include_directories(dem_core PUBLIC include PRIVATE src)
target_link_libraries(dem_core PUBLIC gs_base PRIVATE gs_options)
target_compile_definitions(dem_core PRIVATE GS_VERSION="${PROJECT_VERSION}" GS_GIT_COMMIT="${GS_GIT_COMMIT}")

add_library(dem_io STATIC io/hdf5_file.cpp)
target_include_directories(dem_io PUBLIC io)
target_link_libraries(dem_io PUBLIC dem_core PkgConfig::HDF5 PRIVATE gs_options)
