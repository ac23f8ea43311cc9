add_executable(fracdem fracdem.cpp)
target_link_libraries(fracdem PRIVATE fracdem::core CLI11::CLI11 TBB::tbb fracdem_warnings)
