# Unit tests of the analysis code: cycle moduli, angular distributions, the HDF5 wrapper.
gs_add_gtest(NAME moduli_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/moduli_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME angular_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/angular_test.cpp
             LIBS dem_core LABEL unit)
gs_add_gtest(NAME hdf5_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/hdf5_test.cpp
             LIBS dem_io Threads::Threads LABEL unit)
