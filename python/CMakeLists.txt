# The Python module `surfelwave` (pybind11, numpy arrays in and out), built into build/python/ so
# that PYTHONPATH=build/python finds it. The static library goes into a shared object, so it needs PIC.
set_target_properties(surfelwave PROPERTIES POSITION_INDEPENDENT_CODE ON)

pybind11_add_module(surfelwave_python MODULE surfelwave_python.cpp)
set_target_properties(surfelwave_python PROPERTIES
  OUTPUT_NAME surfelwave
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
target_link_libraries(surfelwave_python PRIVATE surfelwave OpenMP::OpenMP_CXX)
target_compile_definitions(surfelwave_python PRIVATE SURFELWAVE_VERSION="${PROJECT_VERSION}")

# Installed where Debian's interpreter looks: PREFIX/lib/python3.X/dist-packages
# (/usr/local/lib/python3.11/dist-packages for the default prefix).
set(SURFELWAVE_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages"
  CACHE STRING "Where `cmake --install` puts the Python module, relative to the prefix")
if(BUILD_SHARED_LIBS)
  file(RELATIVE_PATH SURFELWAVE_MODULE_TO_LIB /${SURFELWAVE_PYTHON_INSTALL_DIR} /${CMAKE_INSTALL_LIBDIR})
  set_target_properties(surfelwave_python PROPERTIES INSTALL_RPATH "$ORIGIN/${SURFELWAVE_MODULE_TO_LIB}")
endif()
install(TARGETS surfelwave_python LIBRARY DESTINATION ${SURFELWAVE_PYTHON_INSTALL_DIR})
