# rtl_model/: the PE array, built on sim/. Also holds the numeric formats shared with the golden model.
add_library(ercube_rtl INTERFACE)
target_include_directories(ercube_rtl INTERFACE ${ERCUBE_ROOT})
target_link_libraries(ercube_rtl INTERFACE ercube_sim)
