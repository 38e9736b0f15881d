# sim/: the cycle-based simulation kernel. Knows nothing of volumes.
add_library(ercube_sim INTERFACE)
target_include_directories(ercube_sim INTERFACE ${ERCUBE_ROOT})
