# rtl_model/: the PE array, built on sim/. Also holds the numeric formats shared with the golden
# model (numerics.h): the only header the host's golden model and the array have in common.
file(GLOB ERCUBE_RTL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(ercube_rtl STATIC ${ERCUBE_RTL_SOURCES})
target_include_directories(ercube_rtl PUBLIC ${ERCUBE_ROOT})
target_link_libraries(ercube_rtl PUBLIC ercube_sim)

# The numeric formats alone (numerics.h, header-only): what the golden model may take from here.
add_library(ercube_numerics INTERFACE)
target_include_directories(ercube_numerics INTERFACE ${ERCUBE_ROOT})
